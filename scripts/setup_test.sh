#!/usr/bin/env bash
# What only the tests need, beyond scripts/setup.sh, installed where missing (`make test` runs this;
# `make demo` does not): Chromium, for the headless-browser check of report.html
# (tests/metrics/test_report_render.py), and, as root, Slurm (slurm-wlm), for the single-node
# cluster that tests/scripts/test_slurm_render.py starts and stops itself. Without root that test
# skips (its slurmd needs root), so Slurm is not installed then.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v apt-get >/dev/null; then
  echo "setup: no apt-get here: install Chromium (and, as root, Slurm) yourself, or their tests skip"
  exit 0
fi

if ! command -v chromium >/dev/null && ! command -v chromium-browser >/dev/null \
    && ! command -v google-chrome >/dev/null; then
  bash scripts/apt_install.sh "a headless browser for the report.html test" chromium
fi
if [ "$(id -u)" -eq 0 ]; then
  for tool in slurmctld slurmd sbatch; do
    if ! command -v "$tool" >/dev/null; then
      bash scripts/apt_install.sh "a single-node cluster for the Slurm test" slurm-wlm
      break
    fi
  done
fi
