# One robot's readings of the targets its sensor sees at one instant
# (sensor stand-in -> agent, topic target_measurements under the robot's namespace;
# on real hardware, whatever drives the robot's own sensor). SI units, REP 103.
# The sensor sits at the robot's reference point (the point its agent controls).
std_msgs/Header header
uint32 robot_id
# "range_bearing" or "range_only" (thesis Ch. 6, Sec. 6.1.1)
string kind
# one entry per target seen, same order in every array; a target out of range is absent
uint32[] target_ids
# distance from the sensor to the target (m)
float64[] ranges
# direction of the target in the robot's body frame (rad, counter-clockwise from its
# heading); NaN for a range-only sensor
float64[] bearings
