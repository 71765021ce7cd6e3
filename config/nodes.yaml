# The ROS parameters of the graph's nodes: what each node declares (name, typed default, unit, range,
# choices, writable), read by compactor_ros/nodes/_params.py, which gives each entry to rclpy with a
# ParameterDescriptor (docs/graph.md, "Parameters"). Rates, QoS, timeouts and topic names only: model,
# controller and evaluation numbers live in compactor.yaml (one source of the run's numbers).
#
# An entry: NAME: {default, doc, unit, range: [lo, hi], choices: [...], writable: true}. The default's YAML
# type is the parameter's type (1.0 a double, 1 an integer, [""] an empty string array). A topic entry
# `topics.KEY: {topic: WHO}` takes its default name and message type from the bag schema
# (compactor_ros/bag/schema.py); `topics.*` stands for every bag topic but those in `except`. "@MODELS",
# "@SEATS" in choices and the default "@TOPICS" are the catalogue's models, seats and the bag's topics.
# `+GROUP:` in a node's list declares that group's entries there.
groups:
  common:
    config_path:
      default: ""
      doc: "product config YAML (model numbers); '' = the packaged config/compactor.yaml"
    overrides:
      default: [""]
      doc: "config overrides 'key=value' (same as compactor --set)"
    executor:
      default: "events"
      choices: ["events", "single"]
      doc: "rclpy executor"
    autostart:
      default: false
      doc: "configure and activate at start, without a lifecycle manager (nav2's convention; compactor run and
        the launch file drive the transitions, docs/graph.md)"
    topics.ack:
      default: "run/ack"
      doc: "std_msgs/msg/Header readiness/progress acks of paced nodes"
    topics.status: {topic: "plant run state"}
    topics.config:
      default: "run/config"
      doc: "std_msgs/msg/String resolved run configuration (JSON), latched: published by the plant, read by
        nodes given no config_path/overrides"
  follower:
    config_timeout:
      default: 0.0
      unit: "s"
      range: [0.0, 3600.0]
      doc: "wall time to wait for the plant's configuration on topics.config when no config_path/overrides are
        given; 0 = no limit"
    exit_on_finish:
      default: true
      doc: "end (exit code 0) once the plant's run has finished and this node is done; false keeps it running
        until it is stopped"
  scenario:
    model:
      default: ""
      choices: ["", "@MODELS"]
      doc: "vehicle model, one of 1d|2d|3d; '' = run.model of config_path/overrides"
    seat:
      default: ""
      choices: ["", "@SEATS"]
      doc: "seat suspension, one of passive|nss|sac|sac+nss; '' = run.seat of config_path/overrides"
    duration_s:
      default: -1.0
      unit: "s"
      range: [-1.0, 1000000.0]
      doc: "recorded duration; < 0 = run.duration_s of config_path/overrides"
    warmup_s:
      default: -1.0
      unit: "s"
      range: [-1.0, 1000000.0]
      doc: "simulated, unrecorded warm-up; < 0 = run.warmup_s of config_path/overrides"
    seed:
      default: -1
      range: [-1, 2147483647]
      doc: "terrain seed; < 0 = run.seed of config_path/overrides"
  sensor_qos:
    sensor_qos:
      default: "auto"
      choices: ["auto", "reliable", "best_effort"]
      doc: "QoS of the sensor subscriptions: auto = reliable no-loss in lock-step with the plant, best effort
        (accepts reliable and best-effort publishers, ROS sensor-data QoS) in live mode"
  steps:
    topics.steps:
      default: "run/steps"
      doc: "std_msgs/msg/UInt8MultiArray: the plant's step messages, batched (nodes/_lockstep.py)"
  step_source:
    step_source:
      default: "topics"
      choices: ["topics", "batch"]
      doc: "where lock-step data comes from: the per-step topics, or the plant's batch on topics.steps (same
        bytes, one delivery per batch)"
  rt_measures:
    gc_freeze:
      default: false
      doc: "after start-up gc.freeze() and gc.disable(); a bounded young-generation gc.collect runs outside
        the sample path instead (the controller's supervision timer, the real-time plant's guard check between
        steps) (opt-in)"
    rt_priority:
      default: 0
      range: [0, 99]
      doc: "SCHED_FIFO priority of every thread of the process (os.sched_setscheduler; needs CAP_SYS_NICE or
        an rtprio limit, else one warning line and the node goes on); 0 = off"
    cpu_affinity:
      default: ""
      doc: "pin every thread of the process to these CPUs (os.sched_setaffinity), e.g. 0,1 or 2-3 (one CPU:
        1-1, or \"'1'\" on the command line: a bare 1 is an integer); '' = off (one warning line when
        refused)"
    lock_memory:
      default: false
      doc: "mlockall(MCL_CURRENT|MCL_FUTURE) after start-up: no page faults on the sample path (needs
        CAP_IPC_LOCK or a memlock limit, else one warning line; opt-in)"
nodes:
  plant:
    +common:
    +scenario:
    topics.clock: {topic: "published"}
    topics.seat_imu: {topic: "published"}
    topics.floor_imu: {topic: "published"}
    topics.suspension: {topic: "published"}
    topics.command: {topic: "subscribed in lock-step"}
    reply_timeout:
      default: 1.0
      unit: "s"
      range: [0.001, 60.0]
      doc: "lock-step: wall time to wait for the controller's reply per step"
    fallback:
      default: "zero"
      choices: ["zero", "hold"]
      doc: "command when a reply times out: zero force (passive) or hold last"
    wait_for:
      default: [""]
      doc: "nodes (by ack name) whose readiness ack the plant waits for before the first step; [] = automatic:
        the controller when the seat has one, plus every node publishing on topics.ack that is discovered
        within discovery_s"
    pace:
      default: [""]
      doc: "nodes (by ack name) whose progress acks pace the plant: it never leads them by more than
        max_lead_steps (no message lost); [] = automatic: every discovered ack publisher except the controller
        (metrics, recorder)"
    discovery_s:
      default: 1.0
      unit: "s"
      range: [0.0, 60.0]
      doc: "wall time the plant looks for nodes publishing on topics.ack before the first step (automatic
        wait_for/pace)"
    start_timeout:
      default: 30.0
      unit: "s"
      range: [0.0, 600.0]
      doc: "wall time to wait for the nodes in wait_for and their topic matches"
    max_lead_steps:
      default: 400
      range: [1, 900]
      doc: "largest number of steps the plant may run ahead of a paced node; must stay below the sensor QoS
        depth"
    ack_timeout:
      default: 10.0
      unit: "s"
      range: [0.01, 600.0]
      doc: "wall time without progress of a paced node before it is dropped"
    progress_period:
      default: 2.0
      unit: "s"
      range: [0.0, 3600.0]
      doc: "wall period of progress log lines (sim time, RTF); 0 = off"
    warn_throttle:
      default: 2.0
      unit: "s"
      range: [0.0, 600.0]
      doc: "minimum wall time between repeated timeout warnings"
    summary_path:
      default: ""
      doc: "write the run summary JSON (steps, wall time, RTF, misses) here"
    clock_every:
      default: 1
      range: [1, 100]
      doc: "publish /clock every N steps (and at the last one); 1 = every exchange; kept well below
        max_lead_steps (the recorder's progress includes /clock)"
    imu_noise_variance:
      default: 0.0
      unit: "m^2/s^4"
      range: [0.0, 1000000.0]
      doc: "variance put on the IMU linear_acceleration_covariance diagonal (0 = unknown, REP-145); set it
        when a noise model is on"
    step_batch:
      default: 0
      range: [0, 200]
      doc: "also publish the step messages (and the commands received) batched on topics.steps every N steps,
        for consumers with step_source batch; 0 = off; < max_lead_steps"
    +steps:
    realtime:
      default: false
      doc: "advance the model in step with the wall clock at run.dt_exchange (HIL, docs/hil.md): wall-clock
        stamps, sensor-data QoS, the latest command applied, nobody waited for; warm-up simulated before the
        start, unpublished"
    command_timeout_ms:
      default: 50.0
      unit: "ms"
      range: [1.0, 60000.0]
      doc: "realtime: a command older than this (none arrived within it) is not applied: the safe state, zero
        force, until a new one arrives; any stale step makes the exit code 4. Default: above the longest
        healthy gaps measured on a loaded 2-core machine (12-31 ms), a tenth of the seat's resonance period
        (docs/hil.md, 'A safe loop')"
    realtime_stats_period:
      default: 1.0
      unit: "s"
      range: [0.0, 3600.0]
      doc: "realtime: wall period of the timing status on topics.status (jitter, overruns, command age); 0 =
        start and end only"
    timer_slack_ns:
      default: 1000
      unit: "ns"
      range: [0, 1000000]
      doc: "realtime: the loop thread's timer slack (prctl PR_SET_TIMERSLACK): how late the kernel may wake
        its sleep before each step (the kernel's default is 50000); 0 = leave it as inherited"
    +rt_measures:
  controller:
    +common:
    +follower:
    +sensor_qos:
    topics.suspension: {topic: "subscribed"}
    topics.command: {topic: "published"}
    topics.rules: {topic: "published"}
    topics.parameter_changes:
      topic: "published: every live change, stamped with the first sample it applies to"
    rules_decimation:
      default: 100
      range: [1, 1000000]
      doc: "publish the fired rules every N steps"
    command_subscribers:
      default: 1
      range: [0, 100]
      doc: "matched subscribers of the command topic before readiness is acked (the plant, plus the recorder
        when it records commands)"
    deflection_source:
      default: "sensor"
      choices: ["sensor", "estimate"]
      doc: "e, e' from the suspension deflection sensor (topics.suspension) or estimated from the seat and
        floor IMUs (docs/sensors.md)"
    topics.seat_imu: {topic: "subscribed when deflection_source is estimate"}
    topics.floor_imu: {topic: "subscribed when deflection_source is estimate"}
    topics.diagnostics:
      default: "/diagnostics"
      doc: "diagnostic_msgs/msg/DiagnosticArray sensor-fault state (safe state, episodes per stream)"
    diagnostics_period:
      default: 1.0
      unit: "s"
      range: [0.0, 3600.0]
      doc: "period of the sensor diagnostics on the node clock (also sent at every fault event); 0 = events
        only"
    latency_budget_ms:
      default: 2.0
      unit: "ms"
      range: [0.001, 1000.0]
      writable: true
      doc: "deadline of each command: receive (entering the subscription callback) -> after the command
        publish; p50/p99/max and the misses are on the diagnostics and in the final stats line; settable at
        run time (from the next sample answered, recorded on topics.parameter_changes)"
    +rt_measures:
  metrics:
    +common:
    +follower:
    +sensor_qos:
    topics.seat_imu: {topic: "subscribed"}
    topics.floor_imu: {topic: "subscribed; optional in live mode (without it SEAT is not evaluated)"}
    topics.metrics: {topic: "published"}
    publish_period:
      default: 1.0
      unit: "s"
      range: [0.01, 3600.0]
      doc: "period of the running metrics (data time)"
    summary_path:
      default: ""
      doc: "write the final summary JSON here ('' = do not write); the summary is also logged, and made at the
        plant's finish, on SIGINT/SIGTERM/SIGHUP or on the ~/summary service (std_srvs/srv/Trigger)"
    ack_every:
      default: 50
      range: [1, 10000]
      doc: "ack progress every N processed steps"
    +step_source:
    +steps:
    resample_hz:
      default: 0.0
      unit: "Hz"
      range: [0.0, 100000.0]
      doc: "live mode: the rate the sensor stamps are resampled onto; 0 = the sensor's mean stamp rate over
        its first 0.5 s. Lock-step: 0 (samples paired by stamp on the exchange grid); > 0 forces wall-clock
        mode on a plant's data too"
  recorder:
    +common:
    +follower:
    namespaces:
      default: [""]
      doc: "record the graphs of these namespaces into one bag (e.g. [/m1,/m2]); [''] = this node's own
        namespace"
    linger_s:
      default: 1.0
      unit: "s"
      range: [0.0, 60.0]
      doc: "with exit_on_finish: wall time to keep recording after the plant's 'finished' status (the final
        metrics and diagnostics)"
    bag_path:
      default: ""
      doc: "bag directory to create (must not exist)"
    record:
      default: "@TOPICS"
      doc: "logical topics to record (keys of compactor_ros.bag.schema.TOPICS)"
    chunk_size:
      default: 1048576
      unit: "bytes"
      range: [4096, 268435456]
      doc: "MCAP chunk size; a full chunk is on disk at once"
    compression:
      default: "none"
      choices: ["none", "zstd", "lz4"]
      doc: "MCAP chunk compression"
    ack_every:
      default: 50
      range: [1, 10000]
      doc: "ack progress every N recorded steps"
    +step_source:
    +steps:
    topics.*: {topic: "recorded", except: [status]}
live:
  controller.kp_min: "Fuzzy-PID base gain range, eq. 21: k_p = kp_min + (kp_max - kp_min) K_p, K_p in [0.2,
    1]; kp_min <= kp_max"
  controller.kp_max: "Fuzzy-PID base gain range, eq. 21 (see controller.kp_min)"
  controller.ki_min: "Fuzzy-PID base gain range, eq. 21: k_i = ki_min + (ki_max - ki_min) K_i; ki_min <=
    ki_max"
  controller.ki_max: "Fuzzy-PID base gain range, eq. 21 (see controller.ki_min)"
  controller.kd_min: "Fuzzy-PID base gain range, eq. 21: k_d = kd_min + (kd_max - kd_min) K_d; kd_min <=
    kd_max"
  controller.kd_max: "Fuzzy-PID base gain range, eq. 21 (see controller.kd_min)"
  controller.e_max: "Fuzzy-PID normalisation: outer set centre of e (Table 2)"
  controller.ec_max: "Fuzzy-PID normalisation: outer set centre of e' (Table 2)"
  controller.integral_limit: "Fuzzy-PID anti-windup clamp on the integral (a smaller one clamps the running
    integral at the next sample)"
  controller.f_max: "semi-active damper force limit (controller.actuator semi-active only)"
  controller.skyhook_c: "skyhook gain on the absolute seat velocity (controller.law skyhook only)"
  sensing.monitor.stale_after_s: "sensor fault: no message for this long = stale stream"
  sensing.monitor.saturation: "sensor fault: |value| >= this = saturated (0 = no check)"
  sensing.monitor.stuck_n: "sensor fault: the same value this many times in a row = stuck (0 = off, else >=
    2)"
  sensing.monitor.recover_after_n: "sensor fault: good samples that end a fault episode"
removed:
  fast_cdr: "the step topics are always raw CDR bytes now (the rclpy-message path was 10x slower in
    benchmarks/bench_graph.py; docs/graph.md, \"Throughput\"): delete the setting"
exit_codes:  # what each node's --help says (docs/graph.md, "Shutdown")
  plant: "0 = run finished, every step answered; 2 = bad parameter, ROS argument or configuration; 3 = another
    graph writes in this node's namespace (a second plant or controller, or the run was already under way:
    named on stderr; docs/graph.md, 'Many graphs on one network'); 4 = run finished but steps ran on the
    fallback command (missed controller replies; realtime: no command ever, or steps without a fresh command
    within command_timeout_ms: how many and why on the last line); 130/143/129 = stopped by
    SIGINT/SIGTERM/SIGHUP (after an 'interrupted' status)"
  controller: &consumer "0 = the plant's run finished (or interrupted) and this node is done, or a stop signal
    (SIGINT/SIGTERM/SIGHUP); 1 = the plant vanished mid-run; 2 = bad parameter, ROS argument or configuration;
    3 = another graph writes in this node's namespace (a second plant or controller, or the run was already
    under way: named on stderr; docs/graph.md, 'Many graphs on one network')"
  metrics: "0 = the plant's run finished (or interrupted) and the summary is out, or a stop signal
    (SIGINT/SIGTERM/SIGHUP); 1 = the plant vanished mid-run, or its run finished with nothing this node could
    evaluate (no summary); 2 = bad parameter, ROS argument or configuration; 3 = another graph writes in this
    node's namespace (a second plant or controller, or the run was already under way: named on stderr;
    docs/graph.md, 'Many graphs on one network')"
  recorder: *consumer
