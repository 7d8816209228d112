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
  torch_pin=$(grep -o '"torch==[^"]*"' pyproject.toml | tr -d '"')
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q "$torch_pin"
  .venv/bin/python -m pip install -q -e '.[dev]'
  echo "$want" > "$stamp"
fi
