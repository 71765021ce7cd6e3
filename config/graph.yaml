# ROS 2 parameters that `compactor run` and launch/compactor.launch.py give the node graph on top of the
# nodes' own defaults. Every default lives once, in the node parameter table (compactor_ros/nodes/_params.py;
# `<node> --help` lists it, docs/graph.md explains it): list here only what the graph sets differently.
# Model, controller and evaluation numbers come from the configuration (config/compactor.yaml + overrides).
/**:
  ros__parameters:
    use_sim_time: true          # node clocks (log stamps) follow the plant's /clock; data times always
                                # come from header.stamp, so nothing depends on /clock ordering

plant:
  ros__parameters:
    use_sim_time: false         # the plant is the clock source: it must not subscribe its own /clock

recorder:
  ros__parameters:
    use_sim_time: false         # log_time = the message's own stamp; /clock is recorded as a raw topic
