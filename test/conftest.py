"""Session-wide test environment: ROS traffic on loopback, a private domain id and log directory."""

from __future__ import annotations

import os
import tempfile

# Before anything imports rclpy (spec/ros2.md §3): loopback only, unique domain, logs in a temp dir.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
os.environ["ROS_LOG_DIR"] = tempfile.mkdtemp(prefix="compactor-roslog-")
os.environ.setdefault("RCUTILS_CONSOLE_OUTPUT_FORMAT", "[{severity}] [{name}]: {message}")
os.environ.setdefault("MPLBACKEND", "Agg")
