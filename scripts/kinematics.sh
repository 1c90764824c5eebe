#!/usr/bin/env bash
# Start the kinematics node.
node_usage() {
  cat <<'TXT'
kinematics.sh [--ns NS] [--params FILE] [-- ROS_ARGS...]
  --ns NS           ROS namespace (default /snake)
  --params FILE     parameter file (default src/snake_bringup/config/snake.yaml)
TXT
}
node_option() { return 1; }
source "$(dirname "${BASH_SOURCE[0]}")/node.sh"
parse_common "$@"
exec_node kinematics
