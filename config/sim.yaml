# `ros2 run adp_tracker sim --ros-args --params-file config/sim.yaml`
# Defaults are the vineyard.yaml scenario (a field robot with limits, noise and lateral slip).
# `ros2 param describe /sim <name>` shows each parameter's unit and range.
sim:
  ros__parameters:
    wheelbase_m: 0.8
    physics_dt_s: 0.001
    odom_rate_hz: 50.0
    real_time_factor: 1.0
    lockstep: false
    lockstep_timeout_s: 1.0
    cmd_timeout_s: 0.5
    command_type: twist_stamped  # twist_stamped | twist | ackermann (adp_tracker/ros/commands.py)
    initial_x_m: -0.8
    initial_y_m: -1.2
    initial_heading_rad: 1.3962634015954636  # 4*pi/9
    initial_steer_rad: 0.0
    steer_max_rad: 0.6
    steer_rate_max_rad_s: 1.0
    speed_min_m_s: 0.0
    speed_max_m_s: 1.0
    slip_model: lateral        # none | paper | lateral | sideslip
    slip_amplitude: 0.2        # lateral: m/s to the right of the heading
    slip_start_s: 20.0
    slip_stop_s: 140.0
    slip_ratio: 0.0
    paper_steer_rate_rad_s: 1.0
    slip_ref_speed_m_s: 0.1    # lateral slip x min(1, |v|/0.1): a stopped robot is not pushed
    # a time profile replaces the four slip_* shorthand keys above ('' = use them), e.g.
    # "[{t0_s: 20, t1_s: 80, model: lateral, amplitude: 0.2, shape: ramp},
    #   {t0_s: 80, t1_s: 140, model: lateral, amplitude: 0.1, shape: sine, period_s: 20}]"
    slip_profile: ''
    steer_lag_s: 0.0           # steering actuator time constant (0 = ideal)
    steer_gain: 1.0            # actual / commanded steering response (1 = ideal)
    speed_lag_s: 0.0           # speed response time constant (0 = ideal)
    noise_model: white         # white (per sample) | drift (continuous odom, REP-105)
    noise_position_m: 0.01                   # white: σ per sample
    noise_heading_rad: 0.003490658503988659  # white: σ per sample (0.2 deg)
    drift_position_m_per_sqrt_m: 0.002       # drift: σ per √(m travelled)
    drift_heading_rad_per_sqrt_m: 0.0005     # drift: σ per √(m travelled)
    noise_seed: 0
    publish_clock: true
    clock_mode: publish        # publish (own /clock) | follow (another simulator's: fleets,
    #                            docs/fleets.md)
    clock_followers: 0         # publish: simulators following this /clock (lockstep waits)
    frame_prefix: ''           # a fleet's robot1/: robot1/odom → robot1/base_link
    publish_tf: true           # odom → base_link, odom → base_link_truth (needs tf2_msgs)
    diagnostics_period_s: 1.0
    monitor_rate_hz: 10.0      # slip_state [Hz] (and at each slip change; 0 = every step)
    start_min_subscribers: 0   # hold at t = 0 until odom has this many subscribers
