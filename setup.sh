#!/usr/bin/env bash
# One-time set-up on a fresh machine: a virtual environment in .venv with the CPU build of
# PyTorch (installed first, so the project's torch range does not pull a CUDA build), SUMO
# (eclipse-sumo, libsumo), MuJoCo (gymnasium[mujoco]) and this project in editable mode, with its
# test and experts (Stable-Baselines3) extras.
# Safe to re-run: it only installs what is missing.
set -euo pipefail
cd "$(dirname "$0")"
PY="${PYTHON:-python3.11}"
command -v "$PY" >/dev/null 2>&1 || PY=python3
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
if ! .venv/bin/python -c "import torch" >/dev/null 2>&1; then
  .venv/bin/python -m pip install -q "torch==2.13.0"
fi
.venv/bin/python -m pip install -q -e ".[test,lint,experts]"  # lint: import-linter, ruff; experts: SB3 (SAC)
echo "set-up done: $(.venv/bin/python -c 'import torch, libsumo, mujoco; print("torch", torch.__version__, "| libsumo ok | mujoco", mujoco.__version__)')"
