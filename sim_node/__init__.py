"""Kinematic Ackermann simulator with wheel slip (ROS-free model + the `sim` node)."""
