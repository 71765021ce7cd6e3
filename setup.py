"""ament_python package setup: pip installs it, colcon builds it (README, "Use the nodes yourself")."""

import os
from glob import glob

from setuptools import find_packages, setup

package_name = "compactor_ros"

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
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="compactor_ros developers",
    maintainer_email="dev@compactor-ros.invalid",
    description="Soil-compactor seat ride comfort: plant, Fuzzy-PID/NSS seats, ISO 2631-1, rclpy nodes.",
    license="Apache-2.0",
    python_requires=">=3.10",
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
