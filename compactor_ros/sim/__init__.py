"""compactor_ros.sim."""
