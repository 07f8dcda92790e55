#!/usr/bin/env bash
# The main job: run the simulated HMF 2020K4 through the demo path and report.
#   scripts/demo.sh [--short] [--run-dir DIR] [--speed-scale S] [--override FILE ...] [--beyond-paper]
#                   [--payload-on-rope L [--payload-mass M] [--sway-suppression | --hanging-load]]
# Sets up when needed, starts the sim graph (path + control + sim nodes) inside a private
# network namespace, records every kbcrane topic to MCAP, sends the demo waypoint list through
# move_waypoints, waits, prints the summary table (per actuator: max |e|, RMS e, max |u|,
# RMS du/dt, duration), writes the paper-like PNG plots (Figs 13-17 and the tool-point path),
# then shuts the graph down. --short runs the first two segments only (the test suite uses it).
# --override FILE (repeatable): a parameters file read after the crane file by every node, e.g. a
# variant of the crane beside it in kbcrane_bringup/config/ (a bare name is looked up there).
# --beyond-paper: the controller's options beyond the paper (--override beyond_paper.yaml).
# --payload-on-rope L: the payload (--payload-mass M [kg], default 200) hangs on a rope of L [m]
# (rope_length, issue #18); the sim publishes payload_state, the plots add payload_sway.png.
# --sway-suppression: the path generator's sway_suppression on (for the rope's length).
# --hanging-load: the hanging-load preset (--override hanging_load.yaml): sway_suppression with
# spacing, the controller's ff_lead and its sway feedback on payload_state.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
short=0; run_dir=""; speed=""; overrides=(); rope=""; payload="200"; sway=0
while [ $# -gt 0 ]; do
  case "$1" in
    --short) short=1; shift ;;
    --run-dir) run_dir="$2"; shift 2 ;;
    --speed-scale) speed="$2"; shift 2 ;;
    --override) if [ -e "$2" ]; then overrides+=(--override "$(realpath "$2")"); else overrides+=(--override "$2"); fi; shift 2 ;;
    --beyond-paper) overrides+=(--override beyond_paper.yaml); shift ;;
    --hanging-load) overrides+=(--override hanging_load.yaml); shift ;;
    --payload-on-rope) rope="$2"; shift 2 ;;
    --payload-mass) payload="$2"; shift 2 ;;
    --sway-suppression) sway=1; shift ;;
    -h|--help) sed -n '2,19p' "$0"; exit 0 ;;
    *) echo "demo.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
"$here/scripts/setup.sh"
if [ -z "${KBCRANE_NETNS:-}" ]; then
  exec "$here/scripts/isolated.sh" "$0" $([ "$short" = 1 ] && echo --short) \
    ${run_dir:+--run-dir "$run_dir"} ${speed:+--speed-scale "$speed"} ${overrides[@]+"${overrides[@]}"} \
    ${rope:+--payload-on-rope "$rope" --payload-mass "$payload"} $([ "$sway" = 1 ] && echo --sway-suppression)
fi
export MPLBACKEND=Agg
[ -n "$run_dir" ] || run_dir="$here/runs/$(date +%Y%m%d-%H%M%S)-demo"
mkdir -p "$run_dir"
run_dir="$(realpath "$run_dir")"
bin="$here/.venv/bin"
say() { printf '[demo] %s\n' "$*" >&2; }
if [ -n "$rope" ] || [ "$sway" = 1 ]; then
  # The hanging payload as one more override, read after the others (later files win).
  {
    printf '/**:\n  ros__parameters:\n    rope_length: %s\n' "${rope:-0.0}"
    [ -n "$rope" ] && printf '/**/kbcrane_sim_node:\n  ros__parameters:\n    payload_mass: %s\n' "$payload"
    [ "$sway" = 1 ] && printf '/**/kbcrane_path_node:\n  ros__parameters:\n    sway_suppression: true\n'
    true
  } > "$run_dir/payload_on_rope.yaml"
  overrides+=(--override "$run_dir/payload_on_rope.yaml")
  suppression=off; [ "$sway" = 1 ] && suppression=on
  case " ${overrides[*]-} " in *hanging_load.yaml*) suppression="on (hanging_load.yaml: spacing, ff_lead, sway feedback)" ;; esac
  say "payload ${payload} kg on a ${rope:-0} m rope, sway_suppression $suppression"
fi

"$bin/python" - "$run_dir/waypoints.yaml" "$short" <<'PY'
import sys, yaml
from kbcrane_path.waypoints_file import load_demo_path
wps = [list(w) for w in load_demo_path().waypoints]
if sys.argv[2] == "1":
    wps = wps[:2]
yaml.safe_dump({"waypoints": [[float(v) for v in w] for w in wps]}, open(sys.argv[1], "w"))
PY

graph_pid=""; rec_pid=""
cleanup() {
  [ -n "$rec_pid" ] && kill -INT "$rec_pid" 2>/dev/null && wait "$rec_pid" 2>/dev/null || true
  if [ -n "$graph_pid" ] && kill -0 "$graph_pid" 2>/dev/null; then
    kill -TERM "$graph_pid" 2>/dev/null || true
    wait "$graph_pid" 2>/dev/null || true
  fi
}
trap 'say "interrupted"; cleanup; exit 130' INT TERM

say "run folder $run_dir"
"$here/scripts/run_sim.sh" --run-dir "$run_dir" ${overrides[@]+"${overrides[@]}"} > "$run_dir/graph.log" 2>&1 &
graph_pid=$!
# The graph is ready when the path node streams its hold setpoint (it has actuator_state then).
ready=0
for _ in $(seq 30); do
  if "$bin/kbcrane" echo setpoint --count 1 --timeout 2 > /dev/null 2>&1; then ready=1; break; fi
  kill -0 "$graph_pid" 2>/dev/null || break
  sleep 0.5
done
if [ "$ready" != 1 ]; then
  say "the graph did not come up; its log:"; tail -n 30 "$run_dir/graph.log" >&2
  cleanup; exit 1
fi
"$bin/kbcrane" record "$run_dir/demo.mcap" --force > "$run_dir/record.log" 2>&1 &
rec_pid=$!
# The goal goes out once the recorder receives the streams (a loaded machine can take seconds to
# start it; a fixed wait lost the goal's first second).
for _ in $(seq 60); do
  if grep -q "receiving .*setpoint" "$run_dir/record.log" 2>/dev/null \
     && grep -q "receiving .*actuator_state" "$run_dir/record.log" 2>/dev/null; then break; fi
  kill -0 "$rec_pid" 2>/dev/null || { say "the recorder stopped; its log:"; cat "$run_dir/record.log" >&2; cleanup; exit 1; }
  sleep 0.5
done
say "moving through $(grep -c '^- ' "$run_dir/waypoints.yaml") waypoints"
set +e
"$bin/kbcrane" move --file "$run_dir/waypoints.yaml" ${speed:+--speed-scale "$speed"} --wait-timeout 400
move_code=$?
set -e
sleep 1.0
kill -INT "$rec_pid" 2>/dev/null || true
wait "$rec_pid" 2>/dev/null || true
rec_pid=""
kill -TERM "$graph_pid" 2>/dev/null || true
graph_code=0
wait "$graph_pid" || graph_code=$?
graph_pid=""
if [ "$move_code" != 0 ]; then say "the move did not finish (kbcrane move exit $move_code)"; exit 1; fi
"$bin/kbcrane" plot "$run_dir/demo.mcap" --out "$run_dir"
say "plots, summary and recording in $run_dir (open demo.mcap in Foxglove)"
[ "$graph_code" = 0 ] || { say "the graph did not stop cleanly (exit $graph_code); see $run_dir/logs"; exit 1; }
