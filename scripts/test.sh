#!/usr/bin/env bash
# Set up .venv and run the full test suite (pytest's exit code is passed on: 5, no tests
# collected, fails like any other non-zero code).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup_env.sh
exec .venv/bin/python -m pytest "$@"
