"""compactor_ros.comfort."""
