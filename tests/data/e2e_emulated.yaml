# The end-to-end scenario behind the e-puck emulator (--backend emulated), with serial faults:
# robot 0's link drops for 2 s, robot 1's replies get garbage in front, robot 2's replies come
# later than the bridge's read timeout. The formation must still reach its goal.
base: e2e_epuck.yaml
name: e2e_emulated
description: end-to-end test scenario behind the emulator, with link faults
duration: 40.0
events:
  - {t: 12.0, label: "robot 0 link dropped 2 s", fault: {robot: 0, kind: drop, duration: 2.0}}
  - {t: 16.0, label: "robot 1 garbage bytes", fault: {robot: 1, kind: corrupt, bytes: 3, duration: 2.0}}
  - {t: 20.0, label: "robot 2 slow replies", fault: {robot: 2, kind: delay, delay: 0.15, duration: 1.0}}
metrics: {settle_threshold: 0.02, pass_threshold: 0.05}
