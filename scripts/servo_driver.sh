#!/usr/bin/env bash
# Start the servo driver against a real SC16A board (or any serial device).
node_usage() {
  cat <<'TXT'
servo_driver.sh --port DEVICE [--baud BAUD] [--ns NS] [--params FILE] [-- ROS_ARGS...]
  --port DEVICE   serial device of the SC16A board, e.g. /dev/ttyUSB0 (required)
  --baud BAUD     line rate (default: the parameter file's, 9600)
  --ns NS         ROS namespace (default /snake)
  --params FILE   parameter file (default config/snake.yaml)
TXT
}
node_option() {
  case "$1" in
    --port) port=$2 ;;
    --baud) node_ros_args+=(-p "baudrate:=$2") ;;
    *) return 1 ;;
  esac
}
port=
source "$(dirname "${BASH_SOURCE[0]}")/node.sh"
parse_common "$@"
[ -n "$port" ] || { echo "servo_driver.sh: --port DEVICE is required (see --help)" >&2; exit 2; }
[ -e "$port" ] || echo "servo_driver.sh: warning: '$port' does not exist yet; the driver retries until it appears" >&2
node_ros_args+=(-p "port:=$port")
exec_node servo_driver
