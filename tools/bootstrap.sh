#!/usr/bin/env bash
# Idempotent set-up of the repo's environment: .venv, pinned dependencies, the
# imp_msgs interface package (msg_defs/, built with cmake into the venv prefix)
# and the editable imp_ros install. Each step runs only when its inputs changed
# (sha256 stamps in .stamps/), so a warm run takes well under a few seconds.
# Executable script: run it, don't source it. It exports nothing to the caller.
set -euo pipefail

ROOT="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/.." && pwd)"
cd "$ROOT"

VENV="$ROOT/.venv"
PY="$VENV/bin/python"
STAMPS="$ROOT/.stamps"
MSG_BUILD="$ROOT/build/msg_defs"

log() { printf '[bootstrap] %s\n' "$*"; }
die() { printf '[bootstrap] ERROR: %s\n' "$*" >&2; exit 1; }

# sha256 over the given files' names and contents (missing ones count as empty).
hash_files() {
  local f
  for f in "$@"; do
    printf '%s\n' "$f"
    if [[ -f "$f" ]]; then sha256sum < "$f"; else echo missing; fi
  done | sha256sum | cut -d' ' -f1
}
# Every file under the given folders, sorted, NUL-separated.
list_tree() { find "$@" -type f ! -name '*.pyc' ! -path '*/__pycache__/*' -print0 2>/dev/null | LC_ALL=C sort -z; }
hash_tree() { local files=(); mapfile -d '' files < <(list_tree "$@"); hash_files "${files[@]}"; }
stamp_ok()  { [[ -f "$STAMPS/$1" && "$(cat "$STAMPS/$1")" == "$2" ]]; }
stamp_set() { printf '%s\n' "$2" > "$STAMPS/$1"; }

# pip, without the machine's harmless "Location 'file:///opt/...' is ignored" warnings.
pip_q() {
  "$PY" -m pip "$@" 2>&1 | { grep -v "^WARNING: Location 'file:///.*' is ignored" || true; }
  return "${PIPESTATUS[0]}"
}

# --- 1. virtual environment --------------------------------------------------
if [[ -x "$PY" ]] && "$PY" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
  log "venv: present ($VENV), skipped"
else
  if [[ -x "$PY" ]]; then
    die "$VENV exists but its python is not Python 3.11 ($("$PY" --version 2>&1 || true)); move it away and re-run"
  fi
  BASE_PY=""
  if command -v python3.11 >/dev/null 2>&1 && python3.11 -c pass >/dev/null 2>&1; then
    BASE_PY=python3.11
  elif command -v python3 >/dev/null 2>&1 \
       && python3 -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' >/dev/null 2>&1; then
    BASE_PY=python3
  else
    die "Python 3.11 not found (the ROS 2 Jazzy wheels are built for CPython 3.11)"
  fi
  log "venv: creating $VENV with $("$BASE_PY" --version 2>&1)"
  "$BASE_PY" -m venv "$VENV"
  rm -rf "$STAMPS"   # stamps describe the old venv, if any
fi

mkdir -p "$STAMPS"
# One bootstrap at a time (./imp test and ./imp demo may start together).
if command -v flock >/dev/null 2>&1; then
  exec 9>"$STAMPS/bootstrap.lock"
  flock 9
fi

# --- 2. pinned dependencies ---------------------------------------------------
[[ -f requirements.txt && -f constraints.txt ]] || die "requirements.txt or constraints.txt missing in $ROOT"
DEPS_HASH="$(hash_files requirements.txt constraints.txt)"
if stamp_ok deps "$DEPS_HASH"; then
  log "deps: requirements.txt + constraints.txt unchanged, skipped"
else
  log "deps: pip install -r requirements.txt -c constraints.txt"
  if ! pip_q install -q --disable-pip-version-check -r requirements.txt -c constraints.txt; then
    die "pip install failed (see above)"
  fi
  stamp_set deps "$DEPS_HASH"
fi

# --- 3. imp_msgs (msg_defs/, ament_cmake) -----------------------------------------
MSGS_HASH="$(printf '%s\n' "$DEPS_HASH" "$VENV" "$(hash_tree msg_defs)" | sha256sum | cut -d' ' -f1)"
if stamp_ok msgs "$MSGS_HASH" && "$PY" -c 'import imp_msgs.msg' >/dev/null 2>&1; then
  log "imp_msgs: msg_defs/ unchanged and importable, skipped"
else
  log "imp_msgs: building msg_defs/ with cmake into $VENV (build dir build/msg_defs)"
  missing=()
  command -v cmake >/dev/null 2>&1 || missing+=(cmake)
  command -v c++ >/dev/null 2>&1 || missing+=(g++)
  if (( ${#missing[@]} )); then
    if [[ $EUID -eq 0 ]] && command -v apt-get >/dev/null 2>&1; then
      log "imp_msgs: installing ${missing[*]} with apt-get"
      apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
    else
      die "missing build tools: ${missing[*]} (Debian: apt-get install cmake g++)"
    fi
  fi
  # A cache configured for another source/venv path cannot be reused.
  cache="$MSG_BUILD/CMakeCache.txt"
  if [[ -f "$cache" ]] && ! { grep -qxF "CMAKE_INSTALL_PREFIX:PATH=$VENV" "$cache" &&
                              grep -qxF "CMAKE_HOME_DIRECTORY:INTERNAL=$ROOT/msg_defs" "$cache"; }; then
    rm -rf "$MSG_BUILD"
  fi
  MSG_LOG="$MSG_BUILD.log"
  mkdir -p "$(dirname "$MSG_BUILD")"
  if ! {
    AMENT_PREFIX_PATH="$VENV" cmake -S msg_defs -B "$MSG_BUILD" \
      -DCMAKE_PREFIX_PATH="$VENV" -DCMAKE_INSTALL_PREFIX="$VENV" \
      -DPython3_EXECUTABLE="$PY" -DBUILD_TESTING=OFF &&
    AMENT_PREFIX_PATH="$VENV" cmake --build "$MSG_BUILD" -j"$(nproc 2>/dev/null || echo 2)" &&
    cmake --install "$MSG_BUILD"
  } > "$MSG_LOG" 2>&1; then
    tail -n 40 "$MSG_LOG" >&2
    die "building msg_defs failed; full log: $MSG_LOG"
  fi
  if ! err="$("$PY" -c 'from imp_msgs import msg' 2>&1)"; then
    printf '%s\n' "$err" >&2
    die "imp_msgs was built and installed but does not import"
  fi
  stamp_set msgs "$MSGS_HASH"
fi

# --- 4. editable imp_ros install (+ its data files) ---------------------------------
PKG_HASH="$(hash_files setup.py setup.cfg pyproject.toml package.xml resource/imp_ros):$(hash_tree config)"
pkg_installed() {
  [[ -f "$VENV/share/imp_ros/package.xml" && -f "$VENV/share/ament_index/resource_index/packages/imp_ros" ]] &&
  "$PY" - "$ROOT" <<'PYEOF' >/dev/null 2>&1
import json, sys
from importlib.metadata import distribution
d = distribution('imp_ros')
url = json.loads(d.read_text('direct_url.json'))
sys.exit(url.get('url') != 'file://' + sys.argv[1] or not url.get('dir_info', {}).get('editable'))
PYEOF
}
if stamp_ok package "$PKG_HASH" && pkg_installed; then
  log "imp_ros: setup.py/setup.cfg/package.xml/config unchanged and installed, skipped"
else
  log "imp_ros: pip install -e . --no-deps --no-build-isolation (+ data files into $VENV/share)"
  if ! pip_q install -q --disable-pip-version-check -e . --no-deps --no-build-isolation; then
    die "editable install of imp_ros failed (see above)"
  fi
  # PEP 660 editable installs skip setup.py's data_files (setuptools never runs
  # install_data there), so install them the way colcon does for ament_python:
  # ament index marker, package.xml and config/ into <venv>/share.
  rm -rf "$VENV/share/imp_ros"
  if ! out="$(PYTHONWARNINGS=ignore "$PY" setup.py -q install_data -d "$VENV" 2>&1)"; then
    printf '%s\n' "$out" >&2
    die "installing imp_ros data files failed"
  fi
  pkg_installed || die "imp_ros installed but not found as an editable install of $ROOT with share/imp_ros"
  stamp_set package "$PKG_HASH"
fi
