"""What the benchmarks share: running the command line as a user runs it (``run_isph``), and
writing the published outputs, STEM.json (the data) and STEM.md (the table, also printed), under
an output directory created if missing (``write_results``)."""
import json
import os
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run_isph(args, name, run_dir, reuse_dir=None, ranks=1):
    """``isph-petsc run ARGS --output RUN_DIR/NAME.h5 --quiet`` from the repository root (under
    ``mpirun -n RANKS`` if ranks > 1), unless ``reuse_dir`` already holds NAME.summary.json
    (then that run is read instead). Returns (exit code, stderr, the summary dict or None if the
    run failed, the output path); the exit code is None if mpirun is not installed."""
    if reuse_dir and os.path.exists(os.path.join(reuse_dir, name + ".summary.json")):
        out, code, err = os.path.join(reuse_dir, name + ".h5"), 0, ""
    else:
        out = os.path.join(run_dir, name + ".h5")
        cmd = [sys.executable, "-m", "isph_petsc", "run", *args, "--output", out, "--quiet"]
        if ranks > 1:
            mpirun = shutil.which("mpirun")
            if mpirun is None:
                return None, "mpirun not found", None, out
            cmd = [mpirun, "-n", str(ranks), "--oversubscribe"] + cmd
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True,
                           env=mpirun_env() if ranks > 1 else None)
        code, err = p.returncode, (p.stderr + p.stdout if ranks > 1 else p.stderr)
    summary = None
    if code == 0:
        with open(os.path.splitext(out)[0] + ".summary.json") as f:
            summary = json.load(f)
    return code, err, summary, out


# variables an MPI singleton (a parent Python that imported mpi4py, e.g. pytest after collecting
# tests/mpi) leaves in the environment of its children: an mpirun started with them exits 1
# without a word as soon as its ranks initialise MPI
_SINGLETON_PREFIXES = ("PMIX_", "ORTE_", "OMPI_APP_CTX_", "OMPI_COMM_WORLD_", "OMPI_MCA_ess",
                       "OMPI_MCA_orte_", "OMPI_MCA_pmix")


def mpirun_env():
    """The environment for launching ``mpirun`` from a benchmark: this one without what an
    enclosing MPI singleton left behind, and with running as root allowed (the containers'
    default user)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(_SINGLETON_PREFIXES)}
    env.update(OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    return env


def write_results(out, stem, data, md):
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, stem + ".json"), "w") as f:
        json.dump(data, f, indent=1)
    with open(os.path.join(out, stem + ".md"), "w") as f:
        f.write(md)
    print(md)
