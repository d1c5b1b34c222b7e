#!/usr/bin/env bash
# The README's second command (and what .ci/run calls): installs what is missing, then runs the
# test suite with pytest: the serial tests, then the MPI tests under mpirun -n 2.
#   bash scripts/test.sh            the full suite (CI; under 15 minutes on 2 cores)
#   bash scripts/test.sh --quick    the quick suite, to run after every change (at most 3
#                                   minutes on 2 cores): every module, without the tests marked
#                                   slow (the benchmark smoke tests and the long physical runs)
# The serial tests run on as many pytest-xdist workers as the machine has cores (every test is
# one process, or starts its own: nothing is shared between them but the numba cache, which
# numba writes atomically); ISPH_TEST_JOBS=1 runs them in one process, e.g. to read a failure's
# output in order.
# Extra arguments go to pytest, e.g.: bash scripts/test.sh -k mls
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
marks="not mpi"
if [ "${1:-}" = "--quick" ]; then
  marks="not mpi and not slow"
  shift
fi
bash scripts/install.sh
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
.venv/bin/python -m pytest -q -p no:cacheprovider -n "${ISPH_TEST_JOBS:-auto}" -m "$marks" "$@" tests
if compgen -G "tests/mpi/test_*.py" >/dev/null; then
  # a test failing on one rank leaves the other in a collective: bound the wait
  timeout 600 mpirun -n 2 --oversubscribe .venv/bin/python -m pytest -q -p no:cacheprovider -m mpi tests/mpi
fi
