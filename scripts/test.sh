#!/usr/bin/env bash
# The test suite: library tests of each package, then the integration tests that start
# real node processes. Extra arguments go to pytest (e.g. scripts/test.sh -k sc16a).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$SNAKE_ROOT"
exec python -m pytest "$@"
