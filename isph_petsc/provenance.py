"""Where a result came from: the code (git commit, dirty tree, versions), the run (command line,
PETSc options, ranks x threads) and the machine (CPU model, date). Every HDF5 /meta, summary
JSON and bench/results file records it (``provenance()``), so a figure names the commit it was
made at and the software that made it.

Nothing here raises: a fact that cannot be found (no git, not a checkout, no /proc/cpuinfo) is
recorded as "unknown".
"""
import datetime
import functools
import os
import platform
import shlex
import subprocess
import sys

UNKNOWN = "unknown"
_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))


def _git(*args, cwd=_PACKAGE_DIR):
    """git's output for ``args`` in ``cwd``, stripped, or None if git fails or is missing."""
    try:
        p = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        return None
    return p.stdout.strip() if p.returncode == 0 else None


@functools.lru_cache(maxsize=None)
def _git_state(cwd):
    """(commit, dirty) of the checkout holding ``cwd``; dirty means a tracked file differs from
    the commit (untracked files, such as results, do not count)."""
    commit = _git("rev-parse", "HEAD", cwd=cwd)
    if not commit:
        return UNKNOWN, None
    status = _git("status", "--porcelain", "--untracked-files=no", cwd=cwd)
    return commit, (bool(status) if status is not None else None)


def git_state(cwd=_PACKAGE_DIR):
    """{"commit": sha or "unknown", "dirty": bool or None} of the code at ``cwd`` (default: the
    package's own checkout; an installed, non-editable copy has none)."""
    commit, dirty = _git_state(os.path.abspath(cwd))
    return {"commit": commit, "dirty": dirty}


@functools.lru_cache(maxsize=None)
def cpu_model():
    """The CPU's model name (/proc/cpuinfo, else what platform knows, else "unknown")."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or UNKNOWN


def _version(module):
    """The __version__ of ``module``, or "unknown" if it is missing or broken."""
    try:
        mod = __import__(module)
        return str(getattr(mod, "__version__", UNKNOWN))
    except Exception:          # a missing or broken optional module is a fact to record
        return UNKNOWN


@functools.lru_cache(maxsize=None)
def _petsc_version_subprocess():
    try:
        p = subprocess.run([sys.executable, "-c", "from petsc4py import PETSc; "
                            "print('.'.join(map(str, PETSc.Sys.getVersion())))"],
                           capture_output=True, text=True, timeout=60)
        return p.stdout.strip() or UNKNOWN
    except (OSError, subprocess.SubprocessError):
        return UNKNOWN


def petsc_version():
    """PETSc's version: from the running PETSc if this process has one, else from a short child
    process (a benchmark driver must not start MPI itself before it launches mpirun)."""
    mod = sys.modules.get("petsc4py.PETSc")
    if mod is not None:
        return ".".join(map(str, mod.Sys.getVersion()))
    return _petsc_version_subprocess()


def versions():
    """The package's version and those of the libraries the results depend on."""
    from . import __version__
    return {"isph_petsc": __version__, "python": platform.python_version(),
            "numpy": _version("numpy"), "numba": _version("numba"), "petsc": petsc_version(),
            "petsc4py": _version("petsc4py"), "mpi4py": _version("mpi4py"),
            "h5py": _version("h5py")}


# threads that each rank's kernels run on: the numba kernels and the PETSc build used are serial
# today, so one, whatever numba's thread pool holds (recorded beside it as numba_threads)
KERNEL_THREADS = 1


def numba_threads():
    """The size of numba's thread pool (0 if numba is not importable)."""
    try:
        import numba
        return int(numba.get_num_threads())
    except Exception:
        return 0


def provenance(ranks=1, petsc_options=None, argv=None, threads=None):
    """The provenance record of a run or a benchmark (a JSON-able dict)."""
    argv = sys.argv if argv is None else argv
    nthreads = KERNEL_THREADS if threads is None else threads
    return {
        **git_state(),
        "versions": versions(),
        "command_line": " ".join(shlex.quote(a) for a in argv),
        "cwd": os.getcwd(),
        "petsc_options": petsc_options if petsc_options is not None else "",
        "ranks": int(ranks), "threads_per_rank": nthreads,
        "ranks_x_threads": f"{int(ranks)}x{nthreads}", "numba_threads": numba_threads(),
        "cpu_model": cpu_model(), "cpu_count": os.cpu_count(), "host": platform.node(),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }


def describe(prov):
    """One line for the head of a generated table: commit (dirty), date, command."""
    commit = prov.get("commit", UNKNOWN)
    short = commit[:10] if commit != UNKNOWN else commit
    dirty = " (dirty tree)" if prov.get("dirty") else ""
    return (f"commit {short}{dirty}, {prov.get('date', UNKNOWN)}, {prov.get('cpu_model', '')}, "
            f"`{prov.get('command_line', '')}`")
