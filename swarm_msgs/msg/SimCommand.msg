# An event for the simulator (time-line of a run, or an operator).
std_msgs/Header header
# "start": a simulator started with start_paused begins to run sim time (robot_id ignored)
# "off": robot stops, stops talking, stays on the floor as an obstacle
# "on":  a switched-off robot resumes
# "add": a new robot appears at (x, y, theta) (ignored if the id exists)
string action
uint32 robot_id
float64 x
float64 y
float64 theta
