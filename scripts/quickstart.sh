#!/usr/bin/env bash
# The README's first command: installs what is missing (scripts/install.sh, idempotent), then runs
# the default case (the seed's dam break b at 40x80 particles to t sqrt(g/h) = 8; bench/results/dam_break_study.md times it)
# writing HDF5 + XDMF + summary under results/, and plots it against the experiment
# (results/dam_break_pressure_probe.png, _front.png, _snapshots.png, _pressure.png).
# Extra arguments go to the run, e.g.: bash scripts/quickstart.sh -ksp_type bcgs -pc_type jacobi
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash scripts/install.sh
.venv/bin/isph-petsc run dam_break --output results/dam_break.h5 "$@"
.venv/bin/isph-petsc plot results/dam_break.h5
