"""The ROS-facing side of gough_dk_ros: the ``gough_dk`` node, the
``sim_legs`` simulator and the bag tools. These import rclpy (the simulator
and the bag tools only when a function needs it); the numeric core in the
parent package never does."""
