# A realistic case nobody tuned for (issue 25): vineyard.yaml at 0.8 m/s, a lateral slip that
# ramps 0 -> 0.3 m/s over 10-110 s, 2 cm / 0.4 deg odometry noise and a steering actuator
# with a 0.1 s lag. The controller is told the odometry's noise (estimator.*).
scenario:
  name: realistic
  duration_s: 115.0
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
    speed_m_s: 0.8
    turn_speed_m_s: 0.8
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
    slip_profile:                # lateral slip ramping 0 -> 0.3 m/s over 10-110 s
      - {t0_s: 10.0, t1_s: 110.0, model: lateral, amplitude: 0.3, shape: ramp}
    noise_position_m: 0.02
    noise_heading_rad: 0.00698   # 0.4 deg
    noise_seed: 0
    steer_lag_s: 0.1
  controller:
    controller: robust_adp       # its model (model.*) is the vehicle above unless set here
    estimator:                   # the odometry's noise, as above
      position_noise_m: 0.02
      heading_noise_rad: 0.00698
    lqr_i:                       # the steering actuator's lag, as sim.steer_lag_s above
      steer_lag_s: 0.1           # (lqr_i's lag-aware design; 0 = an ideal steering)
  analysis:
    windows:
      tracking: [10.0, 110.0]    # after the initial convergence from q0
