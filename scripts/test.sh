#!/usr/bin/env bash
# The test suite on a fresh machine: set up .venv, build the FMUs once, run pytest.
# Extra arguments go to pytest (e.g. `bash scripts/test.sh tests/unit -k plant`).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export SCV_FMU_DIR="$PWD/build/test-fmus"
rm -rf "$SCV_FMU_DIR"
.venv/bin/python build_fmus.py --out "$SCV_FMU_DIR"
exec .venv/bin/python -m pytest -n 2 --dist loadgroup "$@"
