"""compactor_ros.model."""
