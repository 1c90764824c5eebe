# Parameters of the kinematics node (the node's built-in defaults are the same values).
kinematics:
  ros__parameters:
    l: 0.05
