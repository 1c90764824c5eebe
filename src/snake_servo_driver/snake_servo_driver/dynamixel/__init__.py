"""The ROBOTIS Dynamixel X series (Protocol 2.0): its control table and packets, the
dynamixel-sdk adapter, configuration, start-up set-up, moves, feedback, the core, /diagnostics
and parameters. Only imported when the board is dynamixel (boards.load)."""
