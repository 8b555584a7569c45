# `ros2 run adp_tracker controller --ros-args --params-file config/controller.yaml`
# Defaults are the vineyard.yaml scenario: the robust critic with a field robot's limits.
# Nested mappings become the dotted parameter names (critic.eta, model.limits.steer_max_rad);
# `ros2 param describe controller <name>` gives each one's unit and range.
controller:
  ros__parameters:
    use_sim_time: true
    controller: robust_adp     # robust_adp | paper_adp | frozen_adp | pure_pursuit | stanley
    #                            | mpc | lqr_i | rpp (docs/comparison.md)
    control_rate_hz: 50.0
    control_trigger: timer     # timer | odometry (deterministic with the sim in lockstep)
    command_type: twist_stamped  # twist_stamped (cmd_vel) | twist (cmd_vel, non-standard)
    #                              | ackermann (ackermann_cmd); the same as the sim's
    diagnostics_period_s: 1.0  # wall time between /diagnostics arrays (0 = none)
    monitor_rate_hz: 10.0      # critic_weights, critic_convergence, tracking_error,
    #                            cross_track_error [Hz] (0 = every step); only if subscribed
    odom_timeout_s: 0.5
    first_odom_timeout_s: 5.0  # waiting longer than this for the first odometry: a warning
    frame_prefix: ''           # a fleet's robot1/: odometry in robot1/odom (docs/fleets.md)
    reference_speed_m_s: 0.5   # a path without usable stamps (all 0 / all equal): timed from
    #                            its arrival at this speed (docs/reference.md)
    arrival_accel_m_s2: 0.25   # its ramps (start, curves, the stop at its end)
    arrival_lateral_accel_m_s2: 0.5   # its speed in curves: <= sqrt(this / |curvature|)
    catch_up_ratio: 1.2        # more than catch_up_lag_m behind a schedule: speed capped at
    catch_up_lag_m: 2.0        #   this ratio x the path speed
    tracking_mode: auto        # time (q_d(t)) | path (following: the reference waits) | auto
    #                            (path for paths without usable stamps, time for stamped ones)
    follow_lead_m: 0.25        # path following: the reference at most this far ahead
    model:                     # the controller's model of the robot
      wheelbase_m: 0.8
      limits:
        steer_max_rad: 0.6
        steer_rate_max_rad_s: 1.0
        speed_min_m_s: 0.0
        speed_max_m_s: 1.0
    critic:
      gamma: 0.5               # discount rate (Eq. 6) [1/s]
      eta: 100.0               # regressor forgetting rate (Eq. 19-20) [1/s]
      xi: 50.0                 # learning gain (Eq. 24)
      adaptation_enabled: true
      weight_norm_max: 10000.0
      # q_diag, r_diag, w0: unset = the formulation's defaults (see docs/controller.md)
