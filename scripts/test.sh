#!/usr/bin/env bash
# The test command: set up when needed, then run every test inside a private network namespace
# with only loopback (scripts/isolated.sh). Extra arguments go to pytest, e.g.
#   scripts/test.sh -k planner -x
# Exits non-zero on any failure (and when no test ran).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"
"$here/scripts/setup.sh"
export PYTHONDONTWRITEBYTECODE=1
export MPLBACKEND=Agg
set +e
"$here/scripts/isolated.sh" "$here/.venv/bin/python" -m pytest -p no:cacheprovider --durations=25 "$@"
code=$?
set -e
if [ "$code" -eq 5 ]; then echo "[test] no tests were collected: failing" >&2; exit 1; fi
exit "$code"
