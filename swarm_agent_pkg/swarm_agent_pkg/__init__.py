"""Per-robot agent node and the ROS-free estimation and control core."""
