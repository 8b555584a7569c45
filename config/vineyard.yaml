# The default scenario: the paper's vineyard and start, with what a field robot has:
# actuator limits, 50 Hz odometry/control, odometry noise, lateral slip 0.2 m/s from 20 s.
# `make demo` runs it; the nodes' parameter defaults are these values.
scenario:
  name: vineyard
  duration_s: 170.0           # the schedule ends at 162.8 s: long enough to finish the path
  control_rate_hz: 50.0
  path:
    n_rows: 5
    row_length_m: 10.0
    row_spacing_m: 5.0
    turn_diameter_m: 5.0
    start_x_m: 0.0
    start_y_m: 0.0
    start_heading_rad: 1.5707963267948966   # pi/2: rows run along +y
    first_turn: right
    speed_m_s: 0.5
    turn_speed_m_s: 0.5
    spacing_m: 0.05
  vehicle:                     # the robot: the simulator runs it, the controller models it
    wheelbase_m: 0.8
    steer_max_rad: 0.6
    steer_rate_max_rad_s: 1.0
    speed_min_m_s: 0.0
    speed_max_m_s: 1.0
    accel_max_m_s2: 1.0        # a field robot's drive: the governor holds every command to it
  sim:
    physics_dt_s: 0.001
    initial_x_m: -0.8
    initial_y_m: -1.2
    initial_heading_rad: 1.3962634015954636  # 4*pi/9
    initial_steer_rad: 0.0
    slip_model: lateral
    slip_amplitude: 0.2          # m/s to the right of the heading
    slip_start_s: 20.0
    slip_stop_s: 140.0
    noise_position_m: 0.01
    noise_heading_rad: 0.003490658503988659   # 0.2 deg
    noise_seed: 0
  controller:
    controller: robust_adp       # its model (model.*) is the vehicle above unless set here
  analysis:
    windows:
      tracking: [10.0, 140.0]    # after the initial convergence from q0
