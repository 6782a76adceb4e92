# The end-to-end scenario for --backend epuck (wall time, so short): the robots are emulated
# by a separately started epuck_emulator, as a lab's would be real.
base: e2e_epuck.yaml
name: e2e_robots
description: end-to-end test scenario for the real-robot path, 4 robots, 12 s wall time
duration: 12.0
events: []
