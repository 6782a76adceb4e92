# The simulated overhead camera (1280 x 960, f = 1000 px, barrel distortion), as a ROS
# camera_calibration file: the rendered camera of epuck_experiment_vision and `swarm camera render`.
# A real camera's file comes from ./scripts/swarm camera calibrate (docs/camera.md).
image_width: 1280
image_height: 960
camera_name: overhead
camera_matrix:
  rows: 3
  cols: 3
  data: [1000.0, 0.0, 640.0, 0.0, 1000.0, 480.0, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.12, 0.03, 0.0005, -0.0003, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [1000.0, 0.0, 640.0, 0.0, 0.0, 1000.0, 480.0, 0.0, 0.0, 0.0, 1.0, 0.0]
