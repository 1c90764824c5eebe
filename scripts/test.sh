#!/usr/bin/env bash
# The test suite: mypy over the four packages (mypy.ini: zero errors, strict on the
# rclpy-free cores), then the library tests of each package and the integration tests that
# start real node processes. Extra arguments go to pytest (e.g. scripts/test.sh -k sc16a).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$SNAKE_ROOT"
python -m mypy
exec python -m pytest "$@"
