#!/usr/bin/env bash
# Installs what isph_petsc needs on Debian 12 (bookworm), idempotently:
#   - Debian's PETSc 3.18 / petsc4py / mpi4py / OpenMPI / h5py / matplotlib (apt, only if missing)
#   - a venv at ./.venv made with /usr/bin/python3 --system-site-packages
#   - numba from PyPI into that venv, with numpy pinned to Debian's so pip never upgrades it
#   - this checkout, installed editable, so .venv/bin/isph-petsc exists
# Re-running it when everything is present installs nothing (it only checks).
# Used by the README's quick start, scripts/test.sh (hence .ci/run) and docker/Dockerfile.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
say() { [ -n "${ISPH_INSTALL_QUIET:-}" ] || echo "install: $*" >&2; }

apt_pkgs=(python3-petsc4py python3-mpi4py python3-h5py python3-venv python3-matplotlib
          python3-pytest python3-pytest-xdist openmpi-bin)
missing=()
for p in "${apt_pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" != 0 ]; then
    echo "install: missing Debian packages: ${missing[*]}; run this script as root (or: sudo apt-get install ${missing[*]})" >&2
    exit 1
  fi
  say "apt-get install ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# The real PETSc build that Debian's petsc4py.pth should point to (/usr/lib/petsc comes only
# with the -dev package, which pulls in a full compiler tool-chain; we point at the build instead).
petsc_dir="${PETSC_DIR:-}"
if [ -z "$petsc_dir" ]; then
  petsc_dir=$(ls -d /usr/lib/petscdir/petsc3.*/*-real 2>/dev/null | sort -V | tail -1 || true)
fi
if [ -z "$petsc_dir" ] || [ ! -d "$petsc_dir/lib/python3/dist-packages/petsc4py" ]; then
  echo "install: no real-number PETSc build with petsc4py found under /usr/lib/petscdir; set PETSC_DIR" >&2
  exit 1
fi

if [ ! -x "$venv/bin/python" ]; then
  say "creating $venv (system site packages)"
  /usr/bin/python3 -m venv --system-site-packages "$venv"
fi
site=$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
pth="$site/isph_petsc_petsc_dir.pth"
line="import os; os.environ.setdefault('PETSC_DIR', '$petsc_dir')"
if [ ! -f "$pth" ] || [ "$(cat "$pth")" != "$line" ]; then
  echo "$line" > "$pth"
fi

if ! "$venv/bin/python" -c 'import numba' 2>/dev/null; then
  np=$("$venv/bin/python" -c 'import numpy; print(numpy.__version__)')
  say "pip install numba (numpy pinned to Debian's $np)"
  "$venv/bin/pip" install -q --disable-pip-version-check "numba" "numpy==$np"
fi

if [ ! -x "$venv/bin/isph-petsc" ] || ! "$venv/bin/python" -c 'import isph_petsc' 2>/dev/null; then
  say "pip install -e $root"
  # --no-deps: numpy/h5py/mpi4py/petsc4py come from Debian, numba was installed above; pip cannot
  # see Debian's petsc4py and would otherwise try to build PETSc from source (20+ minutes).
  "$venv/bin/pip" install -q --disable-pip-version-check --no-deps --no-build-isolation -e "$root"
fi

"$venv/bin/python" - <<'PY'
import sys
import numba, numpy, h5py, mpi4py, petsc4py
petsc4py.init([])
from petsc4py import PETSc
v = ".".join(map(str, PETSc.Sys.getVersion()))
print(f"install: ok (python {sys.version.split()[0]}, numpy {numpy.__version__}, numba {numba.__version__}, "
      f"PETSc {v}, mpi4py {mpi4py.__version__}, h5py {h5py.__version__})", file=sys.stderr)
PY
