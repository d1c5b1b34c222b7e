"""The PressureSolver across systems of changing size (particles lost or rows reclassified
between steps): every preconditioner must accept the new size. GAMG in PETSc 3.18 refuses a
resized operator after KSPReset ("Cannot change local size of Amat after use"), which ended
dam-break runs with -pc_type gamg at the first lost particle."""
import subprocess
import sys

import pytest

from conftest import ROOT

SCRIPT = """
import sys
import numpy as np
from isph_petsc.petsc_setup import init_petsc
init_petsc(sys.argv[1:])
from isph_petsc.pressure import PressureSolver
solver = PressureSolver()
for n in (60, 60, 59, 75):
    # 1-D Laplacian with a dominant diagonal; the exact solution of A x = A 1 is 1
    i = np.arange(n)
    rows = [np.array([j for j in (k - 1, k, k + 1) if 0 <= j < n]) for k in i]
    indptr = np.concatenate([[0], np.cumsum([len(r) for r in rows])])
    cols = np.concatenate(rows)
    vals = np.concatenate([np.where(r == k, 2.5, -1.0) for k, r in zip(i, rows)])
    rhs = np.array([vals[indptr[k]:indptr[k + 1]].sum() for k in i])
    x, st = solver.solve(indptr, cols, vals, rhs, 0, n, x0=np.zeros(n))
    assert st.reason > 0 and np.abs(x - 1).max() < 1e-6, (n, st.reason_name, np.abs(x - 1).max())
print("ok")
"""


@pytest.mark.parametrize("pc", [["-pc_type", "ilu"], ["-pc_type", "gamg"],
                                ["-pc_type", "hypre", "-pc_hypre_type", "boomeramg"],
                                ["-pc_type", "jacobi", "-isph_reuse_pc", "3"]],
                         ids=["ilu", "gamg", "boomeramg", "jacobi-reused"])
def test_system_size_may_change_between_solves(pc):
    p = subprocess.run([sys.executable, "-c", SCRIPT, "-ksp_rtol", "1e-10", *pc], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stdout.strip() == "ok", p.stderr[-2000:]
