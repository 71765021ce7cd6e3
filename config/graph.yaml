# ROS 2 parameters of the compactor_ros node graph (ros2.md §5): ROS-level knobs only.
# Model, controller and evaluation numbers come from config_path (config/compactor.yaml + overrides);
# `compactor run` sets config_path to the resolved configuration of the run. Floats are written as floats.
/**:
  ros__parameters:
    use_sim_time: true          # node clocks follow /clock (logging, timeouts); data times always come
                                # from header.stamp (ros2.md §6), so nothing depends on /clock ordering
    executor: events            # rclpy.experimental.EventsExecutor (ros2.md §8: ~2x the default one)
    config_path: ""             # '' = packaged config/compactor.yaml
    topics:
      ack: /run/ack
      status: /run/status

plant:
  ros__parameters:
    use_sim_time: false         # the plant is the clock source: it must not subscribe its own /clock
    reply_timeout: 1.0          # s of wall time per lock-step reply (CARLA bridge: 1 s)
    fallback: zero              # zero force (passive behaviour) | hold (last command)
    start_timeout: 30.0         # s to wait for the other nodes and topic matches
    max_lead_steps: 400         # < sensor QoS depth (1000): a paced consumer never loses a sample
    ack_timeout: 10.0           # s without progress of a paced node before it is dropped
    progress_period: 2.0        # s wall between progress lines
    warn_throttle: 2.0
    imu_noise_variance: 0.0     # no noise model: covariance zeros = unknown (REP-145)
    topics:
      clock: /clock
      seat_imu: /seat/imu
      floor_imu: /cab_floor/imu
      suspension: /seat/suspension
      command: /seat/command

controller:
  ros__parameters:
    rules_decimation: 100       # fired rules on /controller/rules every 100 steps (10 Hz at 1 kHz)
    deflection_source: sensor   # sensor (/seat/suspension) | estimate (from the seat and floor IMUs)
    diagnostics_period: 1.0     # s between sensor-fault diagnostics messages
    topics:
      suspension: /seat/suspension
      command: /seat/command
      rules: /controller/rules
      diagnostics: /diagnostics

metrics:
  ros__parameters:
    publish_period: 1.0         # s of sim time between running values on /metrics
    resample_hz: 0.0            # 0 = lock-step pairing by stamp; > 0 = wall-clock mode resampled to this rate
    ack_every: 50
    topics:
      seat_imu: /seat/imu
      floor_imu: /cab_floor/imu
      metrics: /metrics

recorder:
  ros__parameters:
    use_sim_time: false         # log_time = the message's own stamp; /clock is recorded as a raw topic
    chunk_size: 1048576         # bytes; a full chunk is on disk at once (SIGKILL loses at most one)
    compression: none           # what rosbag2 writes
    ack_every: 50
