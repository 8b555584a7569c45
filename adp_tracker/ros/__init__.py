"""ROS plumbing (rclpy only where a module needs it).

QoS, declared parameters, message conversion, command types, /diagnostics, optional message
packages.
"""
