# True poses of every robot in the arena (simulator ground truth, or the
# overhead camera on real hardware). One entry per robot, same order in every
# array. Robot centre (axle midpoint), metres / radians, REP 103.
std_msgs/Header header
uint32[] ids
# false for a robot that is switched off (it still stands on the floor)
bool[] active
float64[] x
float64[] y
float64[] theta
