"""Plumbing every package of the stack may import: QoS profiles (``qos``), node start-up and
executors (``node_util``), and argument checks of the ROS-free cores (``validate``, numpy only:
importing it loads no ROS module)."""
