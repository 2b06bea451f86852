#!/usr/bin/env bash
# Set up the peer study's two virtual environments, in one command:
#
#     bash bench/peers/setup.sh
#
# - bench/peers/.venv-vtk      : VTK 9.7 (the PyPI `vtk` wheel; renders offscreen through EGL here)
# - bench/peers/.venv-panda3d  : Panda3D 1.10 (needs GLX, so an X server: Xvfb)
# - Xvfb / xvfb-run (Debian's `xvfb`) when missing, with `apt-get update` first, plus Mesa's
#   EGL/GL drivers (the same ones glrender uses).
#
# Idempotent: an existing venv is reused, and pip is skipped entirely when the venv's
# stamp file matches the pinned requirements below (delete the stamp to force a reinstall).
# glrender itself uses the project's own venv (.venv at the repository root; see README.md).
# Environment: PYTHON (interpreter for the venvs, default python3).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
PY="${PYTHON:-python3}"
VTK_REQ="vtk==9.7.1 numpy"
PANDA_REQ="panda3d==1.10.16 numpy"

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

need_apt=0
command -v xvfb-run >/dev/null 2>&1 || need_apt=1
command -v Xvfb >/dev/null 2>&1 || need_apt=1
command -v xauth >/dev/null 2>&1 || need_apt=1
"$PY" -c 'import ensurepip' >/dev/null 2>&1 || need_apt=1
if [ "$need_apt" = 1 ]; then
  echo "setup: installing Xvfb and Mesa's EGL/GL drivers (apt-get)" >&2
  $SUDO apt-get update
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
    xvfb xauth libegl1 libegl-mesa0 libgl1-mesa-dri libglx-mesa0 libosmesa6 python3-venv
fi

make_venv() {  # make_venv DIR REQUIREMENTS...
  local dir="$1"; shift
  local want="$*"
  if [ ! -x "$dir/bin/python" ]; then
    echo "setup: creating $dir" >&2
    "$PY" -m venv "$dir"
  fi
  if [ -f "$dir/.peer-stamp" ] && [ "$(cat "$dir/.peer-stamp")" = "$want" ]; then
    echo "setup: $dir is up to date ($want)" >&2
    return 0
  fi
  echo "setup: installing $want into $dir" >&2
  "$dir/bin/python" -m pip install --disable-pip-version-check -q $want
  printf '%s' "$want" > "$dir/.peer-stamp"
}

make_venv "$HERE/.venv-vtk" $VTK_REQ
make_venv "$HERE/.venv-panda3d" $PANDA_REQ

"$HERE/.venv-vtk/bin/python" -c 'import vtk; print("setup: vtk", vtk.vtkVersion.GetVTKVersion())'
"$HERE/.venv-panda3d/bin/python" -c 'import panda3d; print("setup: panda3d", panda3d.__version__)'
echo "setup: done. Run the study with: .venv/bin/python bench/peers/run.py" >&2
