"""The plant's ROS shell: ``plant_node``."""
