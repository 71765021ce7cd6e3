"""compactor_ros: soil-compactor driver's-seat ride comfort (Jiang et al. 2023) on ROS 2 Jazzy."""

__version__ = "0.1.0"
