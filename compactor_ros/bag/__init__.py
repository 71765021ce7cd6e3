"""compactor_ros.bag."""
