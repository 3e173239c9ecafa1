#!/usr/bin/env bash
# Create .venv (Python 3.11) and install partialmatch with the CPU build of PyTorch.
# torch is pinned to 2.13.0 in pyproject.toml: that is the CPU wheel these machines
# hold locally; an unpinned torch would pull a multi-GB CUDA build.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null 2>&1 || PY=python3
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --disable-pip-version-check -e ".[test]"
