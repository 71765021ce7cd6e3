"""Launch the compactor_ros graph with full ROS 2 (``ros2 launch compactor_ros compactor.launch.py``).

For users with a ROS 2 Jazzy install (the launch wheels do not exist for pip users: they use
``compactor run``). Same nodes and parameters as ``compactor run``: ROS-level knobs from config/graph.yaml,
model numbers from ``config_path`` + ``overrides``. The launch ends when the plant has finished.

    ros2 launch compactor_ros compactor.launch.py model:=3d seat:=sac+nss duration:=60.0 bag:=bags/run1
"""

import os
import time

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription

ARGS = {
    "model": ("3d", "vehicle model: 1d | 2d | 3d (run.model)"),
    "seat": ("sac+nss", "seat: passive | nss | sac | sac+nss (run.seat)"),
    "duration": ("60.0", "recorded duration [s] (run.duration_s)"),
    "warmup": ("10.0", "simulated, unrecorded warm-up [s] (run.warmup_s)"),
    "seed": ("0", "terrain seed (run.seed)"),
    "config_path": ("", "product config YAML ('' = the packaged config/compactor.yaml)"),
    "bag": ("", "bag directory to create (default bags/<model>_<seat>_<time>)"),
    "summary_path": ("", "where the metrics node writes its final summary JSON"),
}


def _setup(context, *_args, **_kwargs):
    arg = {k: LaunchConfiguration(k).perform(context) for k in ARGS}
    share = get_package_share_directory("compactor_ros")
    graph = os.path.join(share, "config", "graph.yaml")
    overrides = [f"run.model={arg['model']}", f"run.seat={arg['seat']}", f"run.duration_s={arg['duration']}",
                 f"run.warmup_s={arg['warmup']}", f"run.seed={arg['seed']}"]
    common = {"config_path": arg["config_path"], "overrides": overrides}
    bag = arg["bag"] or os.path.join(
        "bags", f"{arg['model']}_{arg['seat']}_{time.strftime('%Y%m%d-%H%M%S')}")
    controlled = arg["seat"] in ("sac", "sac+nss")
    waits = ["metrics", "recorder"] + (["controller"] if controlled else [])
    nodes = [
        Node(package="compactor_ros", executable="recorder", name="recorder", output="screen",
             parameters=[graph, common, {"bag_path": os.path.abspath(bag)}]),
        Node(package="compactor_ros", executable="metrics", name="metrics", output="screen",
             parameters=[graph, common, {"summary_path": arg["summary_path"]}]),
    ]
    if controlled:
        nodes.append(Node(package="compactor_ros", executable="controller", name="controller",
                          output="screen", parameters=[graph, common]))
    plant = Node(package="compactor_ros", executable="plant", name="plant", output="screen",
                 parameters=[graph, common, {"wait_for": waits, "pace": ["metrics", "recorder"]}])
    nodes.append(plant)
    # the plant is the time master: when it is done, stop the graph (SIGINT finalises the bag)
    nodes.append(RegisterEventHandler(OnProcessExit(target_action=plant,
                                                    on_exit=[EmitEvent(event=Shutdown())])))
    return nodes


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(k, default_value=v, description=d) for k, (v, d) in ARGS.items()]
        + [OpaqueFunction(function=_setup)]
    )
