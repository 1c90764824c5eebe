"""Servo driver of the snake robot: SC16A protocol, calibration, arrival sync, serial link, board simulator."""
