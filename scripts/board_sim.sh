#!/usr/bin/env bash
# Start the SC16A board simulator on a pseudo-terminal; prints its device path first.
# Options are board_sim's own (see board_sim --help), e.g. --baud 9600.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
exec board_sim "$@"
