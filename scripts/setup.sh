#!/usr/bin/env bash
# Set up a development environment in .venv: torch first (pinned, so that pip takes the CPU
# wheel rather than a multi-GB CUDA build), then gym-cnc with every extra. Safe to rerun.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet "torch==2.13.0"
.venv/bin/python -m pip install --quiet -e ".[dev,cluster]"
echo "gym-cnc is installed in .venv (python: .venv/bin/python)"
