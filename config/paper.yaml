# The paper's run (simulation section, Eq. 29): vineyard path, q0 = [-0.8, -1.2, 4pi/9, 0],
# L = 0.8 m, the `paper` slip D with amplitude 0.5 from 20 s to 140 s, 140 s, the `paper_adp`
# formulation with the Eq. 29 parameters, no actuator limits, perfect odometry.
# The paper's gains are ~1e3 (R^-1 = 100) and its Simulink run is continuous-time: the
# control period must be short for the loop to be stable, so control runs at 1 kHz here.
# Q and R are left to each formulation: paper_adp's defaults are Eq. 29's Q = I, R = 0.01 I;
# `--controller robust_adp` then runs with its own Q, R (setting the paper's here made it
# diverge at the slip onset). docs/reproduction.md reports both formulations on this file.
scenario:
  name: paper
  duration_s: 140.0
  control_rate_hz: 1000.0
  unbounded_commands: true     # the paper has no actuator limits: the governor only stops NaN
  path:
    n_rows: 5
    row_length_m: 10.0
    row_spacing_m: 5.0
    turn_diameter_m: 5.0
    speed_m_s: 0.5
    turn_speed_m_s: 0.5
    spacing_m: 0.05
  vehicle:                     # the paper's simulation has no actuator limits
    wheelbase_m: 0.8
    steer_max_rad: .inf
    steer_rate_max_rad_s: .inf
    speed_min_m_s: -.inf
    speed_max_m_s: .inf
    accel_max_m_s2: .inf
  sim:
    physics_dt_s: 0.001
    initial_x_m: -0.8
    initial_y_m: -1.2
    initial_heading_rad: 1.3962634015954636
    initial_steer_rad: 0.0
    slip_model: paper
    slip_amplitude: 0.5
    slip_start_s: 20.0
    slip_stop_s: 140.0
    paper_steer_rate_rad_s: 1.0
    noise_position_m: 0.0
    noise_heading_rad: 0.0
  controller:
    controller: paper_adp
    estimator:                   # perfect odometry: nothing to filter (paper_adp never does)
      position_noise_m: 0.0
      heading_noise_rad: 0.0
    critic:                      # Eq. 29 (Q = I and R = 0.01 I: paper_adp's defaults)
      gamma: 0.5
      eta: 100.0
      xi: 50.0
