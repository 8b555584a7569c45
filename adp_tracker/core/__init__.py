"""The pure core every runner shares (ROS-free).

Angles, the vehicle and its limits, topic names, statuses, settings validation, the command
governor, the control loop, run data, plain CDR.
"""
