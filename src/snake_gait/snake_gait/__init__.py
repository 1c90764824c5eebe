"""Gait planner of the snake robot: gait tables, synchronised moves and their stepping."""
