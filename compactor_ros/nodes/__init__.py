"""compactor_ros.nodes."""
