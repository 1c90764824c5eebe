# Sourced by run.sh and test.sh: make .venv (first use) and put it on PATH.
#
# With a sourced ROS 2 Jazzy (ROS_DISTRO=jazzy and rclpy importable) the venv sees the
# system site-packages and only the non-ROS requirements are installed; otherwise the ROS
# wheels come from PyPI. A stamp of the inputs keeps later runs quick.
set -euo pipefail

SNAKE_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
VENV="$SNAKE_ROOT/.venv"
PYTHON_BIN=${PYTHON:-python3}

ros_sourced=0
if [ "${ROS_DISTRO:-}" = jazzy ] && "$PYTHON_BIN" -c 'import rclpy' >/dev/null 2>&1; then
  ros_sourced=1
fi

stamp_inputs() {
  cat "$SNAKE_ROOT/requirements.txt" "$SNAKE_ROOT"/src/*/setup.py "$SNAKE_ROOT"/src/*/setup.cfg
  echo "ros_sourced=$ros_sourced"
  # New modules of an editable package need a reinstall only when a package appears.
  (cd "$SNAKE_ROOT" && find src -name __init__.py -not -path '*/test/*' | sort)
}
want=$(stamp_inputs | sha256sum | cut -d' ' -f1)
have=$(cat "$VENV/.snake-stamp" 2>/dev/null || true)

# A test hook: a set-up made slow on purpose (seconds), as a first use whose pip takes minutes.
case "${SNAKE_SETUP_DELAY_S:-}" in
  '') ;;
  *[!0-9]*) echo "env.sh: SNAKE_SETUP_DELAY_S wants whole seconds, got '$SNAKE_SETUP_DELAY_S'" >&2; exit 2 ;;
  *) echo "Setting up (delayed ${SNAKE_SETUP_DELAY_S} s on purpose: SNAKE_SETUP_DELAY_S) ..." >&2
     sleep "$SNAKE_SETUP_DELAY_S" ;;
esac

if [ "$want" != "$have" ]; then
  if [ -x "$VENV/bin/python" ]; then
    echo "Updating $VENV (the requirements or packages changed) ..." >&2
  else
    echo "Setting up $VENV: first use, about 2 minutes (pip installs the ROS 2 wheels and the stack) ..." >&2
  fi
  if [ ! -x "$VENV/bin/python" ]; then
    if [ "$ros_sourced" = 1 ]; then
      "$PYTHON_BIN" -m venv --system-site-packages "$VENV"
    else
      "$PYTHON_BIN" -m venv "$VENV"
    fi
  fi
  reqs="$SNAKE_ROOT/requirements.txt"
  if [ "$ros_sourced" = 1 ]; then
    reqs=$(mktemp)
    grep -v '^ros-jazzy-' "$SNAKE_ROOT/requirements.txt" > "$reqs"
  fi
  echo "  1/2 pip install -r requirements.txt (pinned third-party packages)" >&2
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r "$reqs"
  echo "  2/2 pip install -e src/* (the five packages, editable)" >&2
  # The five packages, editable, so the source tree is what runs.
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps \
    -e "$SNAKE_ROOT/src/snake_msgs_py" -e "$SNAKE_ROOT/src/snake_gait" \
    -e "$SNAKE_ROOT/src/snake_kinematics" -e "$SNAKE_ROOT/src/snake_servo_driver" \
    -e "$SNAKE_ROOT/src/snake_bringup"
  echo "$want" > "$VENV/.snake-stamp"
  echo "$VENV is ready." >&2
fi

export PATH="$VENV/bin:$PATH"
export VIRTUAL_ENV="$VENV"
# ament_index (the .msg files for bag schemas) needs the prefix of the ROS wheels.
if [ "$ros_sourced" = 0 ]; then
  export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
fi
export PYTHONUNBUFFERED=1
