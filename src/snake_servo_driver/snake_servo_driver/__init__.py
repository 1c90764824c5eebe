"""Servo driver of the snake robot: Cytron SC16A and ROBOTIS Dynamixel X boards (sc16a/, dynamixel/, common/), their simulators (sim/) and the ROS node (node.py)."""
