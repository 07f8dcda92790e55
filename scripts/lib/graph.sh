# Shared by run_sim.sh and run_hw.sh: find the nodes, start each as its own process, supervise,
# stop. Sourced, not run. Expects: here (repo); kb_use_nodes sets how nodes are found,
# kb_common_args sets PARAMS, NS, RUN_DIR.

KB_PIDS=()
KB_NAMES=()
KB_STOPPING=0

kb_log() { printf '[%s] %s\n' "$(basename "$0" .sh)" "$*" >&2; }

# kb_use_nodes: which nodes to run, said on stderr. The project's venv when there is one
# (KBCRANE_VENV, or .venv in this checkout); else a sourced colcon install (the nodes in
# <prefix>/lib/<package>/ of an AMENT_PREFIX_PATH entry, as ros2 run finds them) or the nodes
# on PATH; only when none of these has them is the venv set up (scripts/setup.sh).
KB_VENV=""
kb_use_nodes() {
  local venv="${KBCRANE_VENV:-$here/.venv}" prefix
  if [ -n "${KBCRANE_VENV:-}" ] || [ -x "$venv/bin/python" ]; then
    [ -x "$venv/bin/kbcrane_sim_node" ] || "$here/scripts/setup.sh"
    KB_VENV="$venv"
    kb_log "nodes from the venv $venv"
  elif prefix="$(kb_installed_prefix)"; then
    kb_log "nodes from the install $prefix (AMENT_PREFIX_PATH)"
  elif command -v kbcrane_sim_node >/dev/null 2>&1; then
    kb_log "nodes from PATH ($(dirname "$(command -v kbcrane_sim_node)"))"
  else
    kb_log "no venv and no installed kbcrane nodes (source install/setup.bash?): setting up $venv"
    "$here/scripts/setup.sh"
    KB_VENV="$venv"
  fi
}

# kb_installed_prefix: the first AMENT_PREFIX_PATH entry that has kbcrane_bringup installed.
kb_installed_prefix() {
  local p
  local IFS=:
  for p in ${AMENT_PREFIX_PATH:-}; do
    [ -f "$p/share/ament_index/resource_index/packages/kbcrane_bringup" ] && { echo "$p"; return 0; }
  done
  return 1
}

# kb_exe PACKAGE EXECUTABLE: the command of an executable of a package.
kb_exe() {
  local pkg="$1" exe="$2" p
  if [ -n "$KB_VENV" ]; then echo "$KB_VENV/bin/$exe"; return; fi
  local IFS=:
  for p in ${AMENT_PREFIX_PATH:-}; do
    [ -x "$p/lib/$pkg/$exe" ] && { echo "$p/lib/$pkg/$exe"; return; }
  done
  command -v "$exe" || echo "$exe"
}

# kb_crane_file: the installed crane file (share/kbcrane_bringup/config/hmf2020k4.yaml), found
# as the ament index finds it.
kb_crane_file() {
  local prefix
  if [ -n "$KB_VENV" ]; then prefix="$KB_VENV"; else prefix="$(kb_installed_prefix)" || prefix="$here/src/kbcrane_bringup"; fi
  if [ -f "$prefix/share/kbcrane_bringup/config/hmf2020k4.yaml" ]; then
    echo "$prefix/share/kbcrane_bringup/config/hmf2020k4.yaml"
  else
    echo "$here/src/kbcrane_bringup/config/hmf2020k4.yaml"
  fi
}

# kb_start NAME PACKAGE EXECUTABLE [ARGS...]: one node process, output in $RUN_DIR/logs/NAME.log
kb_start() {
  local name="$1" pkg="$2" exe="$3" cmd; shift 3
  cmd="$(kb_exe "$pkg" "$exe")"
  "$cmd" "$@" --ros-args -r "__ns:=$NS" --params-file "$PARAMS" ${KB_ROS_ARGS[@]+"${KB_ROS_ARGS[@]}"} \
    > "$RUN_DIR/logs/$name.log" 2>&1 &
  KB_PIDS+=("$!")
  KB_NAMES+=("$name")
  kb_log "started $name: $cmd (pid $!), log $RUN_DIR/logs/$name.log"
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
  PARAMS="$(kb_crane_file)"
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
      # A bare name that is not a file here is looked up beside the crane file (beyond_paper.yaml).
      --override) if [ ! -f "$2" ] && [ -f "$(dirname "$PARAMS")/$2" ]; then KB_ROS_ARGS+=(--params-file "$(dirname "$PARAMS")/$2")
                  else KB_ROS_ARGS+=(--params-file "$(realpath "$2")"); fi; shift 2 ;;
      *) KB_REST+=("$1"); shift ;;
    esac
  done
  [ -f "$PARAMS" ] || { kb_log "parameters file not found: $PARAMS"; exit 2; }
  case "$NS" in /*) ;; *) NS="/$NS" ;; esac
  [ -n "$RUN_DIR" ] || RUN_DIR="$here/runs/$(date +%Y%m%d-%H%M%S)-$(basename "$0" .sh | sed 's/run_//')"
  mkdir -p "$RUN_DIR/logs"
  RUN_DIR="$(realpath "$RUN_DIR")"
}
