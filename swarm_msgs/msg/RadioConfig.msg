# Radio channel model, changeable during a run (radio degradation events).
std_msgs/Header header
# Every field: NaN or < 0 keeps the current value.
# communication range between true positions (m); 0 or inf means all-to-all
float64 range_m
# probability that one copy of a packet is lost, 0..1
float64 loss_prob
# mean delivery latency (s) and jitter (s, std of a truncated normal added to it)
float64 latency_s
float64 jitter_s
