#!/usr/bin/env bash
# One set-up step for a fresh Debian machine: system libraries, a virtual environment in .venv,
# the CPU build of PyTorch, then simgrasp with its dev tools.
set -euo pipefail
cd "$(dirname "$0")/.."
if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  # open3d needs libusb; MuJoCo renders headless through EGL (libegl1) or OSMesa (libosmesa6).
  need=()
  for p in libusb-1.0-0 libegl1 libgl1 libosmesa6; do
    dpkg -s "$p" >/dev/null 2>&1 || need+=("$p")
  done
  if [ ${#need[@]} -gt 0 ]; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}" >/dev/null
  fi
fi
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
# Install torch first and pinned: an unpinned torch would pull a multi-GB CUDA build.
.venv/bin/python -m pip install -q "torch==2.13.0"
.venv/bin/python -m pip install -q -e ".[dev,ray]"
echo "simgrasp is installed in .venv; activate it with: source .venv/bin/activate"
