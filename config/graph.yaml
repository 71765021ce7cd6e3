# ROS 2 parameters that `compactor run` and launch/compactor.launch.py give the node graph on top of the
# nodes' own defaults. Every default lives once, in the node parameter table (config/nodes.yaml;
# `<node> --help` lists it, docs/graph.md explains it): list here only what the graph sets differently.
# Model, controller and evaluation numbers come from the configuration (config/compactor.yaml + overrides).
#
# use_sim_time is not set: every node keeps ROS's default, false. Data times always come from the messages'
# header.stamp (lock-step: the plant's simulated time; real time: the system time), never from a node's
# clock, so a node on /clock would change nothing in the run but its log stamps, and each node on sim time
# costs the lock-step loop one /clock delivery per step (docs/graph.md, "Time": measured 1.20x against
# 1.33x real time). The plant publishes the lock-step run's clock on `<ns>/clock` for tools (rviz, a node
# of yours given -p use_sim_time:=true -r /clock:=clock); a real-time plant publishes none.

/**/plant:
  ros__parameters:
    step_batch: 20              # its step messages also batched on /run/steps every 20 steps: recorder and
                                # metrics take them from there (one DDS delivery per 20 steps instead of 7
                                # per step; same bytes; docs/graph.md, "Throughput")

/**/metrics:
  ros__parameters:
    step_source: batch          # /seat/imu + /cab_floor/imu from the plant's batch (lock-step)

/**/recorder:
  ros__parameters:
    step_source: batch          # the step topics (and /seat/command) from the plant's batch
