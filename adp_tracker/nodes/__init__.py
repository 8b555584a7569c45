"""The ROS nodes.

Controller (and its parameters, services, diagnostics), reference, recorder. The simulator node
is sim_node/.
"""
