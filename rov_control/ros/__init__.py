"""ROS 2 adapters of the numerical core: controller and reference nodes, their conversions."""
