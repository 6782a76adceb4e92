"""ROS-free, numpy-only simulation models. Nothing in this package may import rclpy.

Modules: ``epuck`` (differential-drive e-puck with step quantization, 16-bit step counters
and odometry drift; an ideal point robot), ``arena`` (disc collisions with each other and
the walls), ``radio`` (range-limited lossy, delayed broadcast channel), ``camera``
(overhead-camera pose fixes with noise and dropouts) and ``targets`` (moving point targets and
the target sensor's range / bearing readings, thesis Ch. 6).

Array convention: one row per robot (``N x d``), float64; SI units (m, rad, s).
"""
