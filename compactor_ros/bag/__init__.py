"""Bag I/O (rosbag2 MCAP and sqlite3, no rclpy): the reader's names here; the writer, the CDR codecs
(``bag.cdr``), playback (``bag.playback``) and the rig's recorded inputs (``bag.rig_samples``) in their
own modules."""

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
