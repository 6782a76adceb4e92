"""ROS-free, numpy-only simulation models. Nothing in this package may import rclpy.

Modules: ``epuck`` (differential-drive e-puck with step quantization, 16-bit step counters
and odometry drift; an ideal point robot), ``arena`` (disc collisions with each other and
the walls), ``radio`` (range-limited lossy, delayed broadcast channel) and ``camera``
(overhead-camera pose fixes with noise and dropouts).

Array convention: one row per robot (``N x d``), float64; SI units (m, rad, s).
"""
