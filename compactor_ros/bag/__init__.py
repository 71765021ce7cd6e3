"""Bag I/O (rosbag2 MCAP and sqlite3, no rclpy): the reader's names here; the writer, the CDR codecs
(``bag.cdr``), playback (``bag.playback``) and the rig's recorded inputs (``bag.rig_samples``) in their
own modules.

The reader's names are loaded on first use (PEP 562), so that importing a light submodule such as
``bag.cdr``, ``bag.schema`` or ``bag.playback`` does not import mcap, numpy and the reader.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__all__ = [
    "ImuSeries",
    "JointStateSeries",
    "TopicInfo",
    "UniformSeries",
    "bag_files",
    "iter_messages",
    "iter_raw",
    "list_topics",
    "read_imu",
    "read_joint_state",
    "topic_info",
]

if TYPE_CHECKING:
    from compactor_ros.bag.reader import (
        ImuSeries,
        JointStateSeries,
        TopicInfo,
        UniformSeries,
        bag_files,
        iter_messages,
        iter_raw,
        list_topics,
        read_imu,
        read_joint_state,
        topic_info,
    )


def __getattr__(name: str) -> Any:
    if name in __all__:
        from compactor_ros.bag import reader

        return getattr(reader, name)
    raise AttributeError(f"module 'compactor_ros.bag' has no attribute {name!r}")
