#!/usr/bin/env bash
# One-time, idempotent set-up of kbcrane on a machine without ROS 2 installed:
#   - Debian build tools (cmake, gcc, g++, iproute2) when missing,
#   - .venv with ROS 2 Jazzy from PyPI wheels and the pinned Python packages,
#   - the CMake-export path fix the PyPI wheels need (see docs: ros-from-pypi),
#   - kbcrane_msgs built with cmake and installed into the venv,
#   - the Python packages under src/ installed editable (kbcrane_msgs aside).
# A second run with nothing changed only checks stamps and takes seconds.
# On a robot PC with apt ROS 2 Jazzy use colcon instead (README, "Real crane").
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"
VENV="${KBCRANE_VENV:-$here/.venv}"
PY="${KBCRANE_PYTHON:-python3.11}"
command -v "$PY" >/dev/null 2>&1 || PY=python3
stamp_dir="$VENV/.kbcrane"
log() { printf '[setup] %s\n' "$*" >&2; }
# One set-up at a time: a second run (another terminal, a test) waits for the first to end
# instead of building into the same folders.
exec 9>"$here/.setup.lock"
flock 9

hash_of() { cat "$@" 2>/dev/null | sha256sum | cut -d' ' -f1; }

# 1. Debian packages, only when missing.
need_apt=()
for tool in cmake:cmake gcc:gcc g++:g++ ip:iproute2 unshare:util-linux; do
  command -v "${tool%%:*}" >/dev/null 2>&1 || need_apt+=("${tool##*:}")
done
if [ ${#need_apt[@]} -gt 0 ]; then
  log "installing Debian packages: ${need_apt[*]}"
  if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need_apt[@]}"
fi
# The live view's browser test drives Debian's chromium (never a browser download);
# --no-install-recommends keeps it to about 26 packages with no upgrades.
if [ ! -x /usr/bin/chromium ] || [ ! -x /usr/bin/chromedriver ]; then
  log "installing Debian packages: chromium chromium-driver"
  if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends chromium chromium-driver
fi

# 2. The venv and pinned packages.
req_hash=$(hash_of scripts/requirements.txt)
if [ ! -x "$VENV/bin/python" ]; then
  log "creating $VENV with $PY"
  "$PY" -m venv "$VENV"
fi
mkdir -p "$stamp_dir"
if [ "$(cat "$stamp_dir/requirements" 2>/dev/null)" != "$req_hash" ]; then
  log "installing pinned Python packages (about 30 s)"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r scripts/requirements.txt
  echo "$req_hash" > "$stamp_dir/requirements"
  rm -f "$stamp_dir/cmake_fix" "$stamp_dir/msgs"
fi

# 3. The wheels' exported CMake files name the wheel build host's include dirs; point them at
#    this interpreter's (configure fails with "includes non-existent path" otherwise).
if [ ! -f "$stamp_dir/cmake_fix" ]; then
  log "rewriting include paths in the wheels' CMake exports"
  "$VENV/bin/python" "$here/scripts/fix_cmake_paths.py" "$VENV"
  touch "$stamp_dir/cmake_fix"
fi

# 4. kbcrane_msgs with cmake, installed into the venv so it imports with no extra environment.
msgs_hash=$(cd src/kbcrane_msgs && hash_of CMakeLists.txt package.xml msg/* srv/* action/*)
if [ "$(cat "$stamp_dir/msgs" 2>/dev/null)" != "$msgs_hash" ] \
   || ! "$VENV/bin/python" -c 'import kbcrane_msgs.msg' >/dev/null 2>&1; then
  log "building kbcrane_msgs (about 30 s)"
  build="$here/build/kbcrane_msgs"
  rm -rf "$build"
  mkdir -p "$build"
  # AMENT_PREFIX_PATH / CMAKE_PREFIX_PATH must be environment variables while cmake configures.
  (
    export AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV"
    export PATH="$VENV/bin:$PATH"
    cmake -S src/kbcrane_msgs -B "$build" -DCMAKE_INSTALL_PREFIX="$VENV" \
      -DPython3_EXECUTABLE="$VENV/bin/python3" -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release \
      > "$build/configure.log" 2>&1 || { tail -40 "$build/configure.log"; exit 1; }
    cmake --build "$build" -j"$(nproc)" > "$build/build.log" 2>&1 || { tail -40 "$build/build.log"; exit 1; }
    cmake --install "$build" > "$build/install.log" 2>&1 || { tail -40 "$build/install.log"; exit 1; }
  )
  "$VENV/bin/python" -c 'import kbcrane_msgs.msg' || { log "kbcrane_msgs does not import after build"; exit 1; }
  echo "$msgs_hash" > "$stamp_dir/msgs"
fi

# 5. The Python packages, editable; their share/ files (the crane's config among them) are
#    linked into the venv's share/ below, so the ament index finds them as in a colcon install.
KB_PY_PACKAGES="kbcrane_bringup kbcrane_base kbcrane_path kbcrane_sim kbcrane_control kbcrane_hw kbcrane_cli kbcrane_view kbcrane_commissioning"
pkgs_hash=$( (cat src/kbcrane_*/setup.py src/kbcrane_*/setup.cfg src/kbcrane_*/package.xml; ls src/kbcrane_bringup/config) 2>/dev/null | sha256sum | cut -d" " -f1)
if [ "$(cat "$stamp_dir/pkgs" 2>/dev/null)" != "$pkgs_hash" ]; then
  log "installing kbcrane Python packages (editable)"
  args=()
  for p in $KB_PY_PACKAGES; do args+=(-e "src/$p"); done
  # --use-pep517: an editable install through setuptools' PEP 660 hook; pip 23's legacy
  # "setup.py develop" fallback fails on ROS's [develop] script_dir option with setuptools 80.
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation --use-pep517 "${args[@]}"
  # pip's editable install leaves out setup.py's data_files: register each package in the ament
  # index and link its share files to the sources, as colcon build --symlink-install does (an
  # edit of the crane file is then seen at once, with no reinstall).
  for p in $KB_PY_PACKAGES; do
    mkdir -p "$VENV/share/$p" "$VENV/share/ament_index/resource_index/packages"
    touch "$VENV/share/ament_index/resource_index/packages/$p"
    ln -sfn "$here/src/$p/package.xml" "$VENV/share/$p/package.xml"
  done
  ln -sfn "$here/src/kbcrane_bringup/config" "$VENV/share/kbcrane_bringup/config"
  echo "$pkgs_hash" > "$stamp_dir/pkgs"
fi
# 6. numba kernels: compile once into their on-disk caches. numba's cache does not notice a
#    change in a helper inlined from another file, so any change in the two packages' sources
#    drops every cache and compiles afresh.
jit_hash=$(hash_of src/kbcrane_base/kbcrane_base/jit.py $(find src/kbcrane_sim/kbcrane_sim src/kbcrane_control/kbcrane_control -name "*.py" | sort) scripts/warm_jit.py)
if [ "$(cat "$stamp_dir/jit" 2>/dev/null)" != "$jit_hash" ]; then
  log "compiling the numba kernels into their caches (about 30-60 s after a change)"
  find src/kbcrane_base src/kbcrane_sim src/kbcrane_control -path '*__pycache__*' \( -name '*.nbi' -o -name '*.nbc' \) -delete
  MPLBACKEND=Agg "$VENV/bin/python" "$here/scripts/warm_jit.py"
  echo "$jit_hash" > "$stamp_dir/jit"
fi
log "ready: $VENV"
