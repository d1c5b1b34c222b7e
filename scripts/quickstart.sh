#!/usr/bin/env bash
# The README's first command: installs what is missing (scripts/install.sh, idempotent), then runs
# the default case (still water at Ny = 50, the seed's Section 5) writing HDF5 + XDMF + summary
# under results/, and plots it (results/still_water_pressure.png, results/still_water_profile.png).
# Extra arguments go to the run, e.g.: bash scripts/quickstart.sh -ksp_type bcgs -pc_type jacobi
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash scripts/install.sh
.venv/bin/isph-petsc run still_water --output results/still_water.h5 "$@"
.venv/bin/isph-petsc plot results/still_water.h5
