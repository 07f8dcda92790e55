# Shared by run_sim.sh and run_hw.sh: start each node as its own process, supervise, stop.
# Sourced, not run. Expects: here (repo), VENV_BIN, PARAMS, NS, RUN_DIR.

KB_PIDS=()
KB_NAMES=()
KB_STOPPING=0

kb_log() { printf '[%s] %s\n' "$(basename "$0" .sh)" "$*" >&2; }

# kb_start NAME EXECUTABLE [ARGS...]: one node process, output in $RUN_DIR/logs/NAME.log
kb_start() {
  local name="$1" exe="$2"; shift 2
  "$VENV_BIN/$exe" "$@" --ros-args -r "__ns:=$NS" --params-file "$PARAMS" ${KB_ROS_ARGS[@]+"${KB_ROS_ARGS[@]}"} \
    > "$RUN_DIR/logs/$name.log" 2>&1 &
  KB_PIDS+=("$!")
  KB_NAMES+=("$name")
  kb_log "started $name (pid $!), log $RUN_DIR/logs/$name.log"
}

# kb_stop_all: SIGINT each node by PID (they go neutral / hold and exit), then SIGKILL stragglers.
kb_stop_all() {
  KB_STOPPING=1
  local i pid
  for i in "${!KB_PIDS[@]}"; do
    pid="${KB_PIDS[$i]}"
    kill -INT "$pid" 2>/dev/null || true
  done
  for _ in $(seq 50); do
    local alive=0
    for pid in "${KB_PIDS[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
    [ "$alive" = 0 ] && break
    sleep 0.1
  done
  for i in "${!KB_PIDS[@]}"; do
    pid="${KB_PIDS[$i]}"
    if kill -0 "$pid" 2>/dev/null; then
      kb_log "${KB_NAMES[$i]} (pid $pid) did not stop in 5 s: SIGKILL"
      kill -KILL "$pid" 2>/dev/null || true
    fi
  done
  wait 2>/dev/null || true
}

# kb_supervise: wait until a node exits or we are told to stop; then stop the rest.
# Exit 0 after Ctrl-C / SIGTERM, 1 when a node died on its own.
kb_supervise() {
  trap 'kb_log "stopping (signal)"; kb_stop_all; exit 0' INT TERM
  echo "$$" > "$RUN_DIR/supervisor.pid"
  local died=""
  while [ -z "$died" ]; do
    local i
    for i in "${!KB_PIDS[@]}"; do
      if ! kill -0 "${KB_PIDS[$i]}" 2>/dev/null; then died="$i"; break; fi
    done
    [ -z "$died" ] && sleep 0.2
  done
  local code=0
  wait "${KB_PIDS[$died]}" 2>/dev/null || code=$?
  kb_log "${KB_NAMES[$died]} (pid ${KB_PIDS[$died]}) exited with code $code: stopping the rest"
  tail -n 20 "$RUN_DIR/logs/${KB_NAMES[$died]}.log" >&2 || true
  kb_stop_all
  exit 1
}

# kb_common_args "$@": parse --params, --ns, --run-dir; the rest stays in KB_REST.
kb_common_args() {
  PARAMS="$here/config/hmf2020k4.yaml"
  NS="/kbcrane"
  RUN_DIR=""
  KB_REST=()
  KB_ROS_ARGS=()
  while [ $# -gt 0 ]; do
    case "$1" in
      --params) PARAMS="$(realpath "$2")"; shift 2 ;;
      --ns) NS="$2"; shift 2 ;;
      --run-dir) RUN_DIR="$2"; shift 2 ;;
      # A node's own /**/<node> section in the parameters file beats -p (rcl's rule), so -p only
      # sets keys that section does not have; --override FILE (same layout as the crane file,
      # read after it) changes any key.
      -p) KB_ROS_ARGS+=(-p "$2"); shift 2 ;;
      --override) KB_ROS_ARGS+=(--params-file "$(realpath "$2")"); shift 2 ;;
      *) KB_REST+=("$1"); shift ;;
    esac
  done
  [ -f "$PARAMS" ] || { kb_log "parameters file not found: $PARAMS"; exit 2; }
  case "$NS" in /*) ;; *) NS="/$NS" ;; esac
  [ -n "$RUN_DIR" ] || RUN_DIR="$here/runs/$(date +%Y%m%d-%H%M%S)-$(basename "$0" .sh | sed 's/run_//')"
  mkdir -p "$RUN_DIR/logs"
  RUN_DIR="$(realpath "$RUN_DIR")"
}
