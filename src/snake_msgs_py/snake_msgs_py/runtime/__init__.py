"""Running the stack: one node (``spin``), several nodes in one process (``container``), a node as a child process (``process``), waiting with a deadline (``deadline``)."""
