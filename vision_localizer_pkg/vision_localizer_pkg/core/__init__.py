"""The overhead camera's ROS-free core: calibration, arena file, marker localisation, rendering."""
