"""ament_python package setup: pip installs it, colcon builds it (README, "Use the nodes yourself")."""

import os
from glob import glob

from setuptools import find_packages, setup

package_name = "compactor_ros"

# What the package imports, as ranges (the tested pins are in requirements.txt). The same set is in
# package.xml by rosdep key; test/graph/test_install.py checks both against the imports and installs the
# package into a fresh venv. The lower bounds were checked: with numpy 2.0.2, scipy 1.13.1, numba 0.60.0,
# matplotlib 3.8.4, rosbags 0.11.6, zstandard 0.20.0, lz4 4.0.2 and PyYAML 6.0.1 test/unit passes but for the
# tests that compare with scipy to the last bit; rosbags 0.11.6 is the first with what bag/storage.py imports
# (rosbags.rosbag2.storage_mcap.decompress) and its 0.x minors change that API.
ROS = [  # ROS 2 Jazzy by its wheels; rclpy's [fastrtps] brings the RMW implementation
    "ros-jazzy-rclpy[fastrtps]>=7.1",
    "ros-jazzy-builtin-interfaces>=2.0",
    "ros-jazzy-rcl-interfaces>=2.0",
    "ros-jazzy-rosgraph-msgs>=2.0",
    "ros-jazzy-std-msgs>=5.3",
    "ros-jazzy-sensor-msgs>=5.3",
    "ros-jazzy-geometry-msgs>=5.3",
    "ros-jazzy-diagnostic-msgs>=5.3",
    "ros-jazzy-std-srvs>=5.3",
    "ros-jazzy-lifecycle-msgs>=2.0",  # managed nodes (rclpy.lifecycle) and compactor run's lifecycle manager
]
RUN = [
    "numpy>=2.0,<3",
    "scipy>=1.13,<2",
    "numba>=0.60",
    "PyYAML>=6.0",
    "rosbags>=0.11.6,<0.12",
    "zstandard>=0.20",
    "lz4>=4.0",
    "matplotlib>=3.8,<4",
    "setuptools",  # numba.pycc: `python -m compactor_ros._native build`
]
DASK = ["dask[distributed]>=2024.1"]  # only for --dask (a scheduler you run); without it: a one-line error
TEST = [
    "pytest>=8",
    "mcap>=1.0",  # an independent MCAP writer/reader
    "scikit-fuzzy>=0.5",  # control/reference.py: the independent check of the fuzzy scheduler
    "networkx>=3",  # skfuzzy.control imports it; scikit-fuzzy does not declare it
    "pillow",  # test_plots reads the PNGs (matplotlib depends on it too)
    *DASK,  # test_sweep runs the --dask path on a LocalCluster
]

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        (os.path.join("share", package_name, "config"), glob("config/*.yaml")),
        (os.path.join("share", package_name, "launch"), glob("launch/*.py")),
    ],
    install_requires=ROS + RUN,
    extras_require={"dask": DASK, "test": TEST},
    zip_safe=True,
    maintainer="compactor_ros developers",
    maintainer_email="dev@compactor-ros.invalid",
    description="Soil-compactor seat ride comfort: plant, Fuzzy-PID/NSS seats, ISO 2631-1, rclpy nodes.",
    license="Apache-2.0",
    python_requires=">=3.11",  # numpy 2.4 / scipy 1.17 (the pins) have no 3.10 wheels (README)
    entry_points={
        "console_scripts": [
            "compactor = compactor_ros.cli.main:main",
            "plant = compactor_ros.nodes.plant_node:main",
            "controller = compactor_ros.nodes.controller_node:main",
            "metrics = compactor_ros.nodes.metrics_node:main",
            "recorder = compactor_ros.nodes.recorder_node:main",
            "player = compactor_ros.nodes.player_node:main",
        ],
    },
)
