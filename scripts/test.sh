#!/usr/bin/env bash
# Run the test suite (unit, 2-rank MPI, regression CI tier). Extra arguments go to pytest,
# e.g. `bash scripts/test.sh -m slow` for the validation tier.
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$PWD/.venv/bin:$PATH"           # mpirun for the 2-rank tests
export NUMBA_CACHE_DIR="${NUMBA_CACHE_DIR:-$PWD/.numba_cache}"
export OMP_NUM_THREADS=1
unset PARSPH_FMA  # the tests check the default build's arithmetic (its bitwise equalities, parsph/backend.py)
exec python -m pytest -p no:cacheprovider "$@"
