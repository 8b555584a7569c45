"""adp_tracker: online-learning critic (ADP, H-infinity) path tracking for Ackermann robots."""
