#!/usr/bin/env bash
# Start the bag recorder.
node_usage() {
  cat <<'TXT'
recorder.sh --output DIR [--ns NS] [--params FILE] [-- ROS_ARGS...]
  --output DIR      bag directory to create (must not exist)
  --ns NS           ROS namespace whose topics are recorded (default /snake)
  --params FILE     parameter file (default src/snake_bringup/config/snake.yaml)
TXT
}
node_option() {
  case "$1" in
    --output) output=$2 ;;
    *) return 1 ;;
  esac
}
output=
source "$(dirname "${BASH_SOURCE[0]}")/node.sh"
parse_common "$@"
[ -n "$output" ] || { echo "recorder.sh: --output DIR is required (see --help)" >&2; exit 2; }
node_ros_args+=(-p "output:=$output")
exec_node recorder
