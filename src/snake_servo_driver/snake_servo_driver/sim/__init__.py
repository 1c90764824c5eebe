"""The simulators: a device on a pseudo-terminal and the byte-timed line (shared), the SC16A
board (board_sim), the Dynamixel bus and servos (dxl_sim), and the replay of recorded bytes
the bag review uses. Uses the boards' pure protocol modules, never a driver core."""
