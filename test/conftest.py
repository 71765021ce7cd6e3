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


def pytest_collection_modifyitems(config, items):
    """Multi-process ROS tests (test/nodes, test/graph) get up to two reruns.

    They depend on DDS discovery and OS scheduling on a shared 2-core machine; a deterministic failure
    still fails all three attempts, while a one-off timing hiccup does not sink the whole CI run.
    """
    import pytest

    for item in items:
        path = str(item.fspath)
        if f"{os.sep}test{os.sep}nodes{os.sep}" in path or f"{os.sep}test{os.sep}graph{os.sep}" in path:
            item.add_marker(pytest.mark.flaky(reruns=2, reruns_delay=1))
