#!/usr/bin/env bash
# Start the simulated crane graph: path + control + sim nodes, each its own process.
#   scripts/run_sim.sh [--params FILE] [--ns /kbcrane] [--run-dir DIR] [--override FILE] [-p name:=value ...]
#                      [--no-control]   (the sim node only: the plant for kbcrane identify)
# Runs inside a private network namespace (scripts/isolated.sh) unless --shared-network is
# given (a robot PC where other machines must see the graph). Ctrl-C / SIGTERM stops every node;
# when one node dies the rest are stopped and the script exits 1. Logs: RUN_DIR/logs/.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
shared=0
control=1
args=()
for a in "$@"; do
  case "$a" in
    --shared-network) shared=1 ;;
    --no-control) control=0 ;;
    -h|--help) sed -n '2,8p' "$0"; exit 0 ;;
    *) args+=("$a") ;;
  esac
done
if [ "$shared" = 0 ] && [ -z "${KBCRANE_NETNS:-}" ]; then
  exec "$here/scripts/isolated.sh" "$0" $([ "$control" = 0 ] && echo --no-control) ${args[@]+"${args[@]}"}
fi
# shellcheck source=lib/graph.sh
. "$here/scripts/lib/graph.sh"
kb_use_nodes
kb_common_args ${args[@]+"${args[@]}"}
[ ${#KB_REST[@]} -eq 0 ] || { kb_log "unknown arguments: ${KB_REST[*]}"; exit 2; }
kb_log "namespace $NS, parameters $PARAMS, run folder $RUN_DIR, ROS_DOMAIN_ID ${ROS_DOMAIN_ID:-0}"
echo "$RUN_DIR" > "$here/runs/latest" 2>/dev/null || true
kb_start sim kbcrane_sim kbcrane_sim_node
if [ "$control" = 1 ]; then
  kb_start control kbcrane_control kbcrane_control_node
  kb_start path kbcrane_path kbcrane_path_node
else
  kb_log "--no-control: the plant only (no controller, no path node)"
fi
kb_supervise
