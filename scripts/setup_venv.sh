#!/usr/bin/env bash
# Create (or reuse) the project's virtual environment at ./.venv.
#
# The environment is heavy (torch + lerobot, ~6 GB), so it is built once per lock-file hash under
# $LEROBOT_VIP_CACHE (default ~/.cache/lerobot-vip) and ./.venv is a symlink to it. A fresh clone
# with an unchanged requirements.lock reuses the cached environment in seconds; a changed lock file
# builds a new one. A build that was killed leaves no ".complete" marker and is rebuilt from scratch.
# Every run re-installs this checkout in editable mode (seconds), so the cached environment always
# points at the clone that last ran it.
set -euo pipefail
cd "$(dirname "$0")/.."

# --- Debian packages: EGL + Mesa for MuJoCo's offscreen rendering (MUJOCO_GL=egl). ---
# FFmpeg 5 shared libraries: torchcodec, LeRobot's default video decoder, loads them (else LeRobot falls back to pyav).
DEB_PACKAGES="libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libavutil57 libavcodec59 libavformat59 libavdevice59 libavfilter8 libswscale6 libswresample4"
missing=""
for pkg in $DEB_PACKAGES; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing="$missing $pkg"
done
if [ -n "$missing" ]; then
  echo "[setup] installing Debian packages:$missing"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $missing
fi

# --- Python 3.12 (lerobot >= 0.5 needs it); pyenv provides it on this machine class. ---
PYTHON="${PYTHON:-}"
if [ -z "$PYTHON" ]; then
  for cand in "$HOME"/.pyenv/versions/3.12*/bin/python3.12 /usr/bin/python3.12 /usr/local/bin/python3.12; do
    [ -x "$cand" ] && PYTHON="$cand" && break
  done
fi
if [ -z "$PYTHON" ] || ! "$PYTHON" -c 'import sys; assert sys.version_info[:2] == (3, 12)' 2>/dev/null; then
  echo "[setup] error: Python 3.12 not found. Install it (e.g. 'pyenv install 3.12') or set PYTHON=/path/to/python3.12." >&2
  exit 1
fi

LOCK_HASH=$( (cat requirements.lock; "$PYTHON" -c 'import sys; print(sys.version)') | sha256sum | cut -c1-16)
CACHE_ROOT="${LEROBOT_VIP_CACHE:-$HOME/.cache/lerobot-vip}"
VENV="$CACHE_ROOT/venv-$LOCK_HASH"

if [ ! -f "$VENV/.complete" ]; then
  echo "[setup] building virtual environment $VENV (one-off, a few minutes)"
  rm -rf "$VENV"
  mkdir -p "$CACHE_ROOT"
  "$PYTHON" -m venv "$VENV"
  log="$CACHE_ROOT/venv-$LOCK_HASH.install.log"
  # Quiet on success; the whole pip log on failure.
  { "$VENV/bin/python" -m pip install --upgrade "pip>=24" && "$VENV/bin/python" -m pip install -r requirements.lock; } \
    > "$log" 2>&1 || { cat "$log"; echo "[setup] error: pip install failed (log: $log)" >&2; exit 1; }
  touch "$VENV/.complete"
fi

if [ -e .venv ] && [ ! -L .venv ]; then
  echo "[setup] error: ./.venv exists and is not the managed symlink; move it away and rerun." >&2
  exit 1
fi
ln -sfn "$VENV" .venv
.venv/bin/python -m pip install -q --no-deps --no-build-isolation -e . > /dev/null 2>&1 \
  || .venv/bin/python -m pip install --no-deps --no-build-isolation -e .
echo "[setup] .venv -> $VENV ready"
