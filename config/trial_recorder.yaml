# trial_recorder: one rosbag2 bag (metadata.yaml v9 + MCAP) per trial, raw CDR as received.
trial_recorder:
  ros__parameters:
    # '*' = every topic of the interface table (leg_common.interfaces, docs/interfaces.md); add
    # '/topic' (the contract's or the graph's type) or '/topic pkg/msg/Type' entries to record more.
    topics: ['*']
    output_dir: trials         # relative to the working directory
    bag_path: ''               # '' = <output_dir>/<UTC date-time>_<strategy>_<height>mm
    trial:
      strategy: unknown
      drop_height: 0.1         # [m]
      description: ''
      metadata_file: ''        # JSON written by drop_trial with every resolved parameter
    queue_depth: 100000        # subscription depth: the recorder may lag, DDS buffers for it
    batch_period: 0.005        # [s] after each take, wait this long: one wake-up (an executor turn, ~1 ms
                               #     of CPU) per batch, not per step (a lockstep trial's largest CPU user)
    checkpoint_period: 0.5     # [s] data on disk at least this often (SIGKILL loses at most this much)
    discovery_period: 0.1      # [s]
    sensor_data_qos: false     # true: best-effort subscriptions
    diagnostics_period: 1.0    # [s]
    realtime_priority: 0       # SCHED_FIFO priority (0 = normal); drop_trial --timing realtime sets one
