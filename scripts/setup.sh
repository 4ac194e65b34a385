#!/usr/bin/env bash
# Create (or refresh) the project's virtual environment in .venv with everything it needs.
# Idempotent: re-running only reinstalls when pyproject.toml or constraints.txt changed.
# constraints.txt pins the versions the reference results and measurements were made with
# (pyproject.toml keeps the ranges the code supports); SCV_UNPINNED=1 installs without it.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv with $($PY --version)"
  "$PY" -m venv .venv
fi
stamp=.venv/.supercav-installed
want=$(cat pyproject.toml constraints.txt | sha256sum | cut -d' ' -f1)
pins=(-c constraints.txt)
if [ "${SCV_UNPINNED:-0}" = 1 ]; then pins=(); want="$want-unpinned"; fi
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "setup: installing dependencies (pip install -e .[test] ${pins[*]})"
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -e ".[test]" "${pins[@]}"
  echo "$want" > "$stamp"
fi
# the controller's compiled inner loops and the plant's compiled contact-free chunk for the
# source tree (the FMUs get their own builds); without a C compiler both run their numpy forms:
# the same numbers, slower
.venv/bin/python fmu_controller/scv_qmm/kernels.py
.venv/bin/python fmu_plant/scv_plant/compiled.py
.venv/bin/python -c "import fmpy, pythonfmu, cvxpy, clarabel, numpy, scipy; print('setup: environment ready')"
