# What one agent believes, for recording and plots (never used for control by others).
std_msgs/Header header
uint32 id
# estimate of the global statistic f (thesis y_i), same order as FormationGoal.f_star
float64[] f_hat
# fused pose estimate of the robot centre (m, rad) and its reference point (m)
float64 x
float64 y
float64 theta
float64 ref_x
float64 ref_y
uint32 neighbor_count
# packets dropped as invalid (NaN/inf, wrong sizes) since start
uint32 rejected_packets
# task-specific extra estimates as named blocks (same packing as RadioPacket)
string[] layout_names
uint32[] layout_sizes
float64[] data
