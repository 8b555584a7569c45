# Parameters of the `reference` node (adp_tracker/nodes/reference.py); defaults = the paper's
# vineyard: 5 rows of 10 m along +y from (0, 0), 5 m apart, half-circle U-turns of 5 m
# diameter, first turn to the right, 0.5 m/s.
reference:
  ros__parameters:
    n_rows: 5
    row_length_m: 10.0
    row_spacing_m: 5.0
    turn_diameter_m: 5.0
    start_x_m: 0.0
    start_y_m: 0.0
    start_heading_rad: 1.5707963267948966
    first_turn: right
    speed_m_s: 0.5
    turn_speed_m_s: 0.5
    accel_m_s2: 0.25
    t_start_s: 0.0
    wheelbase_m: 0.8
    spacing_m: 0.05
    steer_max_rad: 0.6
    waypoints_file: ''
    bag: ''                     # a rosbag2 bag whose last nav_msgs/Path is the reference
    bag_topic: ''               # its Path topic (empty: the only one there is)
    waypoints_noise_m: 0.0      # their position noise: > 0 smooths within it (docs/reference.md)
    publish_reference_pose: false
    reference_pose_rate_hz: 10.0
    frame_prefix: ''            # a fleet's robot1/: the path in robot1/odom (docs/fleets.md)
