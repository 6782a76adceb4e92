# An event for the simulator (time-line of a run, or an operator).
std_msgs/Header header
# "start": a simulator started with start_paused begins to run sim time (robot_id ignored)
# "off": robot stops, stops talking, stays on the floor as an obstacle
# "on":  a switched-off robot resumes
# "add": a new robot appears at (x, y, theta) (ignored if the id exists)
# e-puck emulator only (epuck_bridge_pkg epuck_emulator), faults of robot_id's serial link:
# "link_drop": the device disappears for x sim seconds (then a new pseudo-terminal)
# "link_delay": every reply is held x wall seconds, for y sim seconds (0: until changed)
# "link_corrupt": x random bytes are glued in front of every reply, for y sim seconds (0: until changed)
string action
uint32 robot_id
float64 x
float64 y
float64 theta
