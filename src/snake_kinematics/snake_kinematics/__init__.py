"""Kinematics of the snake robot: eqs. 1-12 of Khan et al., the chained four-bars, the body
shape and the body's quasi-static motion in the world (core modules import no rclpy)."""
