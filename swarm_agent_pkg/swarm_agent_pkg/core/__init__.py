"""ROS-free, numpy-only algorithm core. Nothing in this package may import rclpy.

Array convention: one row per agent (``N x d``), float64; matrices over agents are ``N x N``.
"""
