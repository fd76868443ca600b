#!/usr/bin/env bash
# install_torch.sh VENV: torch 2.13.0 into the virtualenv VENV, the CPU build where it can be had,
# then one line saying which build is there. A torch 2.13.0 already in VENV stays, whatever its
# build (a CUDA build installed by hand before the set-up: README "Set-up").
# The CPU build is the local version 2.13.0+cpu: first from pip's configured indexes and
# find-links (where they hold it), else from PyTorch's CPU index; where neither has it, pip's own
# choice of torch==2.13.0 (on a stock pip on Linux x86_64, PyPI's CUDA build: gigabytes), said so.
set -euo pipefail
VENV=$1
TORCH=2.13.0
CPU_INDEX=https://download.pytorch.org/whl/cpu
PY="$VENV/bin/python"

if ! "$PY" -c "import sys, torch; sys.exit(torch.__version__.split('+')[0] != '$TORCH')" 2>/dev/null; then
  if "$PY" -m pip install -q "torch==$TORCH+cpu" 2>/dev/null; then
    :
  elif echo "setup: torch==$TORCH+cpu is not on pip's indexes here; trying PyTorch's CPU index" \
       && "$PY" -m pip install -q --retries 1 --timeout 30 "torch==$TORCH+cpu" --extra-index-url "$CPU_INDEX"; then
    :
  else
    echo "setup: no CPU build torch==$TORCH+cpu to be had; installing torch==$TORCH as pip chooses"
    "$PY" -m pip install -q "torch==$TORCH"
  fi
fi
"$PY" -W ignore -c "import torch; cuda = torch.version.cuda
print('setup: torch', torch.__version__, '(CPU build)' if cuda is None else f'(CUDA {cuda} build; CUDA available here: {torch.cuda.is_available()})')"
