#!/usr/bin/env bash
# Set up a development environment in .venv: torch first (pinned, so that pip takes the CPU
# wheel rather than a multi-GB CUDA build), then gym-cnc with every extra. Safe to rerun: when
# pyproject.toml, this script and the interpreter are unchanged since the last successful run
# (recorded in .venv/.gym-cnc-setup), it checks that the packages are there and returns in about a
# second. The install is editable, so edits to the code never need a rerun. --force reinstalls.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
STAMP=.venv/.gym-cnc-setup
FORCE=0
if [ "${1:-}" = "--force" ]; then
    FORCE=1
elif [ $# -gt 0 ]; then
    echo "usage: scripts/setup.sh [--force]" >&2
    exit 2
fi
if [ ! -x .venv/bin/python ]; then
    "$PYTHON" -m venv .venv
fi
want=$({ cat pyproject.toml "$0"; .venv/bin/python -VV; } | sha256sum | cut -d' ' -f1)
if [ "$FORCE" = 0 ] && [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$want" ] \
    && .venv/bin/python -c "import importlib.util as u, sys
sys.exit(any(u.find_spec(m) is None for m in ('gym_cnc', 'torch', 'stable_baselines3', 'casadi', 'ray', 'pytest')))"; then
    echo "gym-cnc in .venv is up to date (scripts/setup.sh --force reinstalls)"
    exit 0
fi
rm -f "$STAMP"
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet "torch==2.13.0"
.venv/bin/python -m pip install --quiet -e ".[dev,cluster]"
echo "$want" > "$STAMP.tmp" && mv "$STAMP.tmp" "$STAMP"
echo "gym-cnc is installed in .venv (python: .venv/bin/python)"
