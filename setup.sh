#!/usr/bin/env bash
# One-command set-up: a virtual environment in .venv with the pinned CPU torch first
# (a looser torch pulls a multi-GB CUDA build), then the lab and its test extras.
# Idempotent: a second run only re-installs when pyproject.toml changed.
set -euo pipefail
cd "$(dirname "$0")"
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
stamp=.venv/.slm_lab_installed
want=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "setup: installing into .venv (log: .venv/setup.log)"
  torch_pin=$(grep -o '"torch==[^"]*"' pyproject.toml | tr -d '"')
  pip() { .venv/bin/python -m pip install -q "$@" >>.venv/setup.log 2>&1 || { cat .venv/setup.log; exit 1; }; }
  pip --upgrade pip
  pip "$torch_pin"
  pip -e '.[dev]'
  echo "$want" > "$stamp"
fi
