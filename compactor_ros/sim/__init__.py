"""compactor_ros.sim: the in-process closed loop (Plant + controller, no ROS)."""

from compactor_ros.sim.loop import simulate
from compactor_ros.sim.result import SimResult

__all__ = ["SimResult", "simulate"]
