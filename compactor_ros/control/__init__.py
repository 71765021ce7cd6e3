"""compactor_ros.control."""
