# The arena of the e-puck experiments (epuck_experiment*.yaml): eight e-pucks with 50 mm markers
# on their tops (52 mm above the floor), six 100 mm floor markers around the working area
# (robots start in [-0.8, 0.8]^2 m). Print them with ./scripts/swarm camera markers (docs/camera.md).
dictionary: DICT_4X4_50
floor_markers:
  40: {x: -1.0, y: -0.72, size: 0.10}
  41: {x: 1.0, y: -0.72, size: 0.10}
  42: {x: 1.0, y: 0.72, size: 0.10}
  43: {x: -1.0, y: 0.72, size: 0.10}
  44: {x: 0.0, y: -0.8, size: 0.10}
  45: {x: 0.0, y: 0.8, size: 0.10}
robots:
  10: {robot_id: 0, size: 0.05, height: 0.052}
  11: {robot_id: 1, size: 0.05, height: 0.052}
  12: {robot_id: 2, size: 0.05, height: 0.052}
  13: {robot_id: 3, size: 0.05, height: 0.052}
  14: {robot_id: 4, size: 0.05, height: 0.052}
  15: {robot_id: 5, size: 0.05, height: 0.052}
  16: {robot_id: 6, size: 0.05, height: 0.052}
  17: {robot_id: 7, size: 0.05, height: 0.052}
