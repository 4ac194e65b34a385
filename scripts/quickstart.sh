#!/usr/bin/env bash
# One command on a fresh machine: set up .venv, build both FMUs, run the paper's 1 m depth step.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/python build_fmus.py --out build/fmus
.venv/bin/python orchestrate.py scenarios/paper_nominal.yaml --force
echo "quickstart: results in results/paper_nominal/ (result.csv, summary.json, *.png)"
