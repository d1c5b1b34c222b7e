import os
import re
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


def pytest_collection_modifyitems(config, items):
    """The benchmark smoke tests (tests/bench) are slow by nature: outside the quick suite
    (scripts/test.sh --quick runs -m "not slow"); elsewhere a test says so with
    @pytest.mark.slow."""
    bench = os.path.join(ROOT, "tests", "bench") + os.sep
    for item in items:
        if str(item.fspath).startswith(bench):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def petsc_solver():
    """An in-process PressureSolver with default options except a tight rtol (1e-12)."""
    from isph_petsc.petsc_setup import init_petsc
    init_petsc(["-ksp_rtol", "1e-12"])
    from isph_petsc.pressure import PressureSolver
    return PressureSolver()


def check_provenance(prov, command_word):
    """A provenance record (isph_petsc.provenance) that names this checkout's commit, the
    library versions, the command (containing ``command_word``), ranks x threads, the CPU and
    the date."""
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True,
                          text=True).stdout.strip()
    assert re.fullmatch(r"[0-9a-f]{40}", prov["commit"]) and prov["commit"] == head
    assert isinstance(prov["dirty"], bool)
    for lib in ("isph_petsc", "numpy", "numba", "petsc", "petsc4py", "mpi4py", "h5py"):
        assert re.match(r"\d+\.\d+", prov["versions"][lib]), (lib, prov["versions"])
    assert command_word in prov["command_line"]
    assert prov["ranks"] >= 1 and prov["threads_per_rank"] >= 1
    assert prov["ranks_x_threads"] == f"{prov['ranks']}x{prov['threads_per_rank']}"
    assert prov["cpu_model"] and prov["date"].startswith("20")
