#!/usr/bin/env bash
# Create the virtual environment .venv if it is missing (reuse it if present) and install
# lfd_ros into it with ROS 2 Jazzy's rclpy from PyPI wheels and the test tools.
# Re-installs only when a requirements or packaging file changed.
set -euo pipefail
cd "$(dirname "$0")/.."

python=${PYTHON:-}
if [ -z "$python" ]; then
  for candidate in python3.11 python3; do
    if command -v "$candidate" >/dev/null 2>&1; then python=$candidate; break; fi
  done
fi
[ -n "$python" ] || { echo "setup_env: no python3.11 or python3 on PATH" >&2; exit 1; }

if [ ! -x .venv/bin/python ]; then
  echo "setup_env: creating .venv with $python" >&2
  "$python" -m venv .venv
fi

stamp=.venv/.lfd_ros-installed
wanted=$(cat requirements.txt requirements-ros.txt requirements-dev.txt setup.py setup.cfg package.xml scripts/venv_install.cfg \
  | sha256sum | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" != "$wanted" ]; then
  echo "setup_env: installing dependencies into .venv" >&2
  .venv/bin/python -m pip install --quiet --disable-pip-version-check \
    -r requirements.txt -r requirements-ros.txt -r requirements-dev.txt
  # scripts/venv_install.cfg puts the console scripts in .venv/bin (setup.cfg puts them in
  # lib/lfd_ros for colcon and `ros2 run`).
  DIST_EXTRA_CONFIG="$PWD/scripts/venv_install.cfg" .venv/bin/python -m pip install --quiet \
    --disable-pip-version-check --no-deps --no-build-isolation -e .
  echo "$wanted" > "$stamp"
fi
