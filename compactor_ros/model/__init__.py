"""compactor_ros.model: element laws, vehicle assembly, the numba plant (no ROS, no file I/O)."""

from compactor_ros.model.plant import Measurement, Plant

__all__ = ["Measurement", "Plant"]
