#!/usr/bin/env bash
# Run every benchmark (bench/bench_*.py) inside the private network namespace; write
# bench/results.json and bench/results.md (the table the README shows).
#   bench/run_all.sh [NAME ...]     e.g. bench/run_all.sh sim path
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$here/scripts/setup.sh"
# KEEP_CAPS (root only): bench_control's SCHED_FIFO run is granted, as on a tuned robot PC.
if [ -z "${KBCRANE_NETNS:-}" ]; then KBCRANE_NETNS_KEEP_CAPS=1 exec "$here/scripts/isolated.sh" "$0" "$@"; fi
cd "$here"
out="$here/bench/out"; mkdir -p "$out"
names=("$@")
if [ ${#names[@]} -eq 0 ]; then
  for f in bench/bench_*.py; do n="$(basename "$f" .py)"; names+=("${n#bench_}"); done
fi
failed=()
for n in "${names[@]}"; do
  echo "=== bench $n ===" >&2
  extra=()
  case "$n" in
    control) extra=(--rt-priority 40) ;;           # also the SCHED_FIFO run (a tuned robot PC)
    kill) extra=(--transport both --kills 30) ;;    # UDP (the default) against shared memory
  esac
  if ! "$here/.venv/bin/python" "bench/bench_$n.py" "${extra[@]}" --json "$out/$n.json"; then failed+=("$n"); fi
done
"$here/.venv/bin/python" "$here/bench/collect.py" "$out" "$here/bench/results.json" "$here/bench/results.md"
if [ ${#failed[@]} -gt 0 ]; then echo "benchmarks that failed to run: ${failed[*]}" >&2; exit 1; fi
