"""The Cytron SC16A board: its protocol, calibration (paper Tables 2 and 3), arrival planning,
the core that schedules the line, reply checks, tracking, /diagnostics and parameters."""
