# `ros2 run adp_tracker recorder --ros-args --params-file config/recorder.yaml`
# Records the run's topics, unchanged (raw CDR), into a rosbag2 MCAP bag (see docs/analysis.md).
recorder:
  ros__parameters:
    use_sim_time: true           # message log times from the sim clock
    topics:                      # names from interfaces.MSG_TYPES, or 'name:pkg/msg/Type';
      - odom                     # the default: what the analysis reads ('all' adds
      - ground_truth/odom        # cross_track_error, critic_convergence)
      - cmd_vel                  # the command of command_type (ackermann: ackermann_cmd)
      - reference_path
      - joint_states
      - critic_weights           # at the controller's monitor_rate_hz
      - controller_status
      - slip_state               # at the sim's monitor_rate_hz and at each slip change
      - tracking_error           # at monitor_rate_hz: path following's reference point
    command_type: twist_stamped  # twist_stamped | twist | ackermann: as the controller's
    diagnostics_period_s: 1.0    # wall time between /diagnostics arrays (0 = none)
    bag_path: ''                 # '' = adp_run_YYYYmmdd_HHMMSS in the working directory
    on_existing: error           # error | rename (bag_path_1, _2, ...; logged)
    queue_depth: 1000            # subscription history depth (no drops on bursts)
    storage_chunk_size_bytes: 262144   # a chunk is written once it holds this many bytes
    flush_period_s: 1.0          # ... or at the latest this long (wall time) after its first message
