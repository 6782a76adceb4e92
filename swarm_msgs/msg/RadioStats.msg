# Cumulative counters of the radio channel since it started.
std_msgs/Header header
uint64 sent
uint64 delivered
# dropped by random loss
uint64 dropped_loss
# not delivered because the receiver was out of range (counted per receiver)
uint64 dropped_range
# malformed packets refused by the radio
uint64 dropped_invalid
