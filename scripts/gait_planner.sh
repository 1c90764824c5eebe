#!/usr/bin/env bash
# Start the gait planner.
node_usage() {
  cat <<'TXT'
gait_planner.sh [--gait NAME|FILE] [--cycles N] [--ns NS] [--params FILE] [-- ROS_ARGS...]
  --gait NAME|FILE  built-in gait (khan, serpenoid) or a YAML/CSV gait file
  --cycles N        gait cycles (0 = forever)
  --ns NS           ROS namespace (default /snake)
  --params FILE     parameter file (default src/snake_bringup/config/snake.yaml)
TXT
}
node_option() {
  case "$1" in
    --gait) node_ros_args+=(-p "gait:=$2") ;;
    --cycles) node_ros_args+=(-p "cycles:=$2") ;;
    *) return 1 ;;
  esac
}
source "$(dirname "${BASH_SOURCE[0]}")/node.sh"
parse_common "$@"
exec_node gait_planner
