#!/usr/bin/env bash
# Set up .venv and run the main job: lfd demo on the bundled bags.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup_env.sh
exec .venv/bin/lfd demo "$@"
