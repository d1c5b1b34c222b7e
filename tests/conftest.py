import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED = os.path.join(os.path.dirname(ROOT), "shared")
CLI = [sys.executable, "-m", "isph_petsc"]


def run_cli(args, **kw):
    """Runs the CLI as a user would (a fresh process, so PETSc options never leak between runs)."""
    return subprocess.run(CLI + list(args), capture_output=True, text=True, cwd=kw.pop("cwd", ROOT),
                          timeout=kw.pop("timeout", 300), **kw)


@pytest.fixture(scope="session")
def petsc_solver():
    """An in-process PressureSolver with default options except a tight rtol (1e-12)."""
    from isph_petsc.petsc_setup import init_petsc
    init_petsc(["-ksp_rtol", "1e-12"])
    from isph_petsc.pressure import PressureSolver
    return PressureSolver()
