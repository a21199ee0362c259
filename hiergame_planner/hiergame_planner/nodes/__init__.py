"""ROS 2 nodes: thin rclpy adapters over the core (replay lives in the replay package)."""
