"""Test support of snake_servo_driver (imported by its tests; not used at run time)."""
