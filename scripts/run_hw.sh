#!/usr/bin/env bash
# Start the real-crane graph: path + control + hw (CAN) nodes, each its own process.
#   scripts/run_hw.sh [--interface socketcan] [--channel can0] [--bitrate 500000]
#                     [--params FILE] [--ns /kbcrane] [--run-dir DIR] [--override FILE] [-p name:=value ...]
#                     [--emulator]   (also start the CAN-side I/O emulator: no crane needed)
#                     [--no-control] (the hw node only, with or without the emulator: kbcrane identify)
# With a real interface (socketcan, pcan, kvaser, ...) the nodes share the host network (the
# CAN interface must be visible); ROS discovery stays on this host
# (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless already set). With virtual or udp_multicast
# (emulator, tests) everything runs in a private network namespace.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
interface="socketcan"; channel="can0"; bitrate="500000"; emulator=0; control=1
args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --interface) interface="$2"; shift 2 ;;
    --channel) channel="$2"; shift 2 ;;
    --bitrate) bitrate="$2"; shift 2 ;;
    --emulator) emulator=1; shift ;;
    --no-control) control=0; shift ;;
    -h|--help) sed -n '2,11p' "$0"; exit 0 ;;
    *) args+=("$1"); shift ;;
  esac
done
if [ "$emulator" = 1 ] && [ "$interface" = socketcan ]; then interface="udp_multicast"; channel="${KBCRANE_UDP_CHANNEL:-239.74.163.2}"; fi
case "$interface" in
  virtual|udp_multicast)
    if [ -z "${KBCRANE_NETNS:-}" ]; then
      exec "$here/scripts/isolated.sh" "$0" --interface "$interface" --channel "$channel" --bitrate "$bitrate" \
        $([ "$emulator" = 1 ] && echo --emulator) $([ "$control" = 0 ] && echo --no-control) ${args[@]+"${args[@]}"}
    fi ;;
  *) export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}" ;;
esac
# shellcheck source=lib/graph.sh
. "$here/scripts/lib/graph.sh"
kb_use_nodes
kb_common_args ${args[@]+"${args[@]}"}
[ ${#KB_REST[@]} -eq 0 ] || { kb_log "unknown arguments: ${KB_REST[*]}"; exit 2; }
kb_log "CAN $interface/$channel at $bitrate bit/s, namespace $NS, parameters $PARAMS, run folder $RUN_DIR"
KB_ROS_ARGS+=(-p "interface:=$interface" -p "channel:=$channel" -p "bitrate:=$bitrate")
if [ "$emulator" = 1 ]; then
  # The emulator's sim plant reads each --override file too (kb_common_args made them --params-file).
  emu_args=(); prev=""
  for a in ${KB_ROS_ARGS[@]+"${KB_ROS_ARGS[@]}"}; do [ "$prev" = --params-file ] && emu_args+=(--override "$a"); prev="$a"; done
  "$(kb_exe kbcrane_hw kbcrane_can_emulator)" --interface "$interface" --channel "$channel" --params "$PARAMS" \
    ${emu_args[@]+"${emu_args[@]}"} > "$RUN_DIR/logs/emulator.log" 2>&1 &
  KB_PIDS+=("$!"); KB_NAMES+=("emulator")
  kb_log "started emulator: $(kb_exe kbcrane_hw kbcrane_can_emulator) (pid $!), log $RUN_DIR/logs/emulator.log"
fi
kb_start hw kbcrane_hw kbcrane_hw_node
KB_ROS_ARGS=("${KB_ROS_ARGS[@]:0:${#KB_ROS_ARGS[@]}-6}")
if [ "$control" = 1 ]; then
  kb_start control kbcrane_control kbcrane_control_node
  kb_start path kbcrane_path kbcrane_path_node
else
  kb_log "--no-control: the plant only (no controller, no path node)"
fi
kb_supervise
