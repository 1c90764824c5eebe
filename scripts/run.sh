#!/usr/bin/env bash
# Bring up the whole snake graph under one namespace, run the gait, record a bag.
#
#   scripts/run.sh [--cycles N] [--bag DIR] [--board sc16a|dynamixel] [--port DEVICE] [--baud BAUD]
#                  [--ns NS] [--arrivals FILE] [--sim-args "..."] [--no-report]
#   scripts/run.sh --drive [--demo] [--cycles N] ...   (driven by cmd_vel)
#   scripts/run.sh --separate | --one-process [--executor events|python] ...
#
# Sets up .venv on first use (scripts/env.sh), then runs the bring-up (snake_bringup, from
# src/snake_bringup), which starts, watches and stops the graph; --help lists every option.
# Bags go to bags/ and node logs to log/run_<date>_<time>/ in this repository.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
exec snake_bringup --bag-root "$SNAKE_ROOT/bags" --log-root "$SNAKE_ROOT/log" "$@"
