#!/usr/bin/env bash
# Start the servo driver against a real SC16A board or Dynamixel bus (or any serial device).
node_usage() {
  cat <<'TXT'
servo_driver.sh --port DEVICE [--board sc16a|dynamixel] [--baud BAUD] [--ns NS] [--params FILE] [-- ROS_ARGS...]
  --port DEVICE   serial device of the board, e.g. /dev/ttyUSB0 (required)
  --board BOARD   sc16a (default) or dynamixel (ROBOTIS X series through a U2D2)
  --baud BAUD     line rate (default: the parameter file's, 9600 for sc16a, 57600 for dynamixel)
  --ns NS         ROS namespace (default /snake)
  --params FILE   parameter file (default src/snake_bringup/config/snake.yaml)
TXT
}
node_option() {
  case "$1" in
    --port) port=$2 ;;
    --baud) baud=$2 ;;
    --board) board=$2; node_ros_args+=(-p "board:=$2") ;;
    *) return 1 ;;
  esac
}
port= baud= board=sc16a
source "$(dirname "${BASH_SOURCE[0]}")/node.sh"
parse_common "$@"
[ -n "$port" ] || { echo "servo_driver.sh: --port DEVICE is required (see --help)" >&2; exit 2; }
[ -e "$port" ] || echo "servo_driver.sh: warning: '$port' does not exist yet; the driver retries until it appears" >&2
node_ros_args+=(-p "port:=$port")
if [ -n "$baud" ]; then
  node_ros_args+=(-p "$board.baudrate:=$baud")   # sc16a.baudrate or dynamixel.baudrate
fi
exec_node servo_driver
