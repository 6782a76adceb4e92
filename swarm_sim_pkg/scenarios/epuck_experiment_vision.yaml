# epuck_experiment.yaml seen by the rendered overhead camera (issue 21): every second the
# simulator's ground truth is rendered as a 1280 x 960 frame (camera_render_node: the shipped
# calibration config/camera_overhead.yaml, f = 1000 px with barrel distortion, 2 m above the
# floor and tilted 4 deg; the arena file config/arena_epuck.yaml, 50 mm markers 52 mm up on the
# robots, six 100 mm floor markers; blur 0.8 px, noise 2 grey levels, uneven light), and the real
# localizer (localizer_node, source image) finds the camera from the floor markers and every
# robot from its marker, in lock step. The agents get these fixes with their own covariances
# (about 1 mm) instead of the stand-in's 2 cm noise. Measured: docs/camera.md.
base: epuck_experiment.yaml
name: epuck_experiment_vision
description: "the demo's experiment seen by a rendered overhead camera, located by the real ArUco pipeline"
camera: {pipeline: rendered, height: 2.0, tilt: 4.0, blur: 0.8, image_noise: 2.0}
