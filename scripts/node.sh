# Sourced by the per-node start scripts: common options, then exec the node.
#
#   <script> [--ns NS] [--params FILE] [node options] [-- more ROS arguments]
#
# --ns defaults to /snake, --params to src/snake_bringup/config/snake.yaml (every parameter of the graph);
# arguments after `--` are passed on after `--ros-args` (e.g. -p name:=value, -r a:=b).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"

node_ns=/snake
node_params="$SNAKE_ROOT/src/snake_bringup/config/snake.yaml"
node_ros_args=()
node_extra=()

# parse_common "$@": fills the variables above; node-specific options are left to the
# caller through a function `node_option NAME VALUE` (defined before sourcing) that returns
# 0 when it took the option.
parse_common() {
  while [ $# -gt 0 ]; do
    case "$1" in
      --ns) node_ns=${2:?--ns needs a namespace}; shift 2 ;;
      --params) node_params=${2:?--params needs a YAML file}; shift 2 ;;
      --) shift; node_extra+=("$@"); break ;;
      -h|--help) node_usage; exit 0 ;;
      --*)
        if [ $# -ge 2 ] && node_option "$1" "$2"; then shift 2
        else echo "$(basename "$0"): unknown option '$1' (see --help)" >&2; exit 2; fi ;;
      *) echo "$(basename "$0"): unexpected argument '$1' (see --help)" >&2; exit 2 ;;
    esac
  done
  if [ ! -f "$node_params" ]; then
    echo "$(basename "$0"): parameter file '$node_params' does not exist" >&2
    exit 2
  fi
}

# exec_node EXECUTABLE: replace the shell with the node (so signals reach it directly).
exec_node() {
  exec "$1" --ros-args -r "__ns:=$node_ns" --params-file "$node_params" \
    "${node_ros_args[@]}" "${node_extra[@]}"
}
