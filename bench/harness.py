"""What every benchmark shares, in one place:

* where things are: ``ROOT`` (the checkout, put on ``sys.path`` so that ``isph_petsc`` imports
  however a script is started) and ``RESULTS`` (bench/results, the default of ``--out``). The
  reference data are found by ``isph_petsc.refdata`` ($ISPH_PETSC_DATA, then ../shared/data);
* running the command line as a user runs it: ``run_isph`` (``isph-petsc run``, serially or
  under ``mpirun -n N --oversubscribe``, with PETSc options and a timeout; the parsed summary,
  the output path and, on failure, a ``RunFailed`` naming the command and the tail of its
  stderr) and ``plot`` (``isph-petsc plot``);
* the command-line flags the scripts share: ``arg_parser`` (``--quick``, ``--out DIR``);
* writing the published outputs, each with its provenance (git commit and dirty flag, versions,
  command line, CPU, date: see isph_petsc.provenance): STEM.json with a "provenance" entry
  (``write_json``), STEM.md with a first line naming the commit (``write_md``; ``md_table`` is
  the one markdown table formatter), both at once and printed (``write_results``), and a footer
  on a figure (``stamp``).
"""
import argparse
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from typing import NamedTuple, Optional

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, "bench", "results")
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
# the command line as a user starts it, with the interpreter running the benchmark (the venv's)
CLI = [sys.executable, "-m", "isph_petsc"]


# ---------------------------------------------------------------------------------- flags
def arg_parser(doc, quick=True, out=True):
    """An argparse parser for a benchmark script: ``doc`` (its docstring) shown as written, with
    the flags the scripts share: ``--quick`` (a switch; ``quick`` may be its help text; False:
    none) and, unless ``out`` is False, ``--out DIR`` (default bench/results)."""
    ap = argparse.ArgumentParser(description=doc,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    if quick:
        ap.add_argument("--quick", action="store_true",
                        help=quick if isinstance(quick, str) else None)
    if out:
        ap.add_argument("--out", default=RESULTS,
                        help="directory for the results files (default bench/results)")
    return ap


# ---------------------------------------------------------------------------------- running
class Run(NamedTuple):
    """One ``isph-petsc run``: its summary (None if it failed), the output path (FILE.h5), the
    exit code (0 for a reused run, None if it could not start), its stderr (under mpirun with
    its stdout), the command (None for a reused run), the process's wall seconds and the peak
    resident memory of its largest process [MB] (None for a reused run)."""
    summary: Optional[dict]
    output: str
    returncode: Optional[int]
    stderr: str
    command: Optional[list]
    elapsed_s: float
    peak_rss_mb: Optional[float]


class RunFailed(RuntimeError):
    """A run that exited non-zero or could not start; ``.run`` is its Run."""

    def __init__(self, run):
        """The error of ``run``: its command, exit code and the last 2,000 characters of its
        stderr."""
        self.run = run
        what = shlex.join(run.command) if run.command else "isph-petsc run"
        super().__init__(f"{what} failed (exit {run.returncode}):\n{run.stderr.strip()[-2000:]}")


class MpirunNotFound(RunFailed):
    """A run on several ranks with no ``mpirun`` on the PATH."""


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


def _spawn(cmd, env, timeout):
    """``cmd`` from the repository root: (exit code, stdout, stderr, peak RSS [MB] from wait4).
    Output goes through temporary files (no pipe to fill); after ``timeout`` seconds the
    process is killed and subprocess.TimeoutExpired raised."""
    with tempfile.TemporaryFile("w+", errors="replace") as fo, \
            tempfile.TemporaryFile("w+", errors="replace") as fe:
        p = subprocess.Popen(cmd, cwd=ROOT, stdout=fo, stderr=fe, env=env)
        killed = threading.Event()

        def kill():
            """Ends the run at its timeout."""
            killed.set()
            p.kill()
        timer = threading.Timer(timeout, kill) if timeout else None
        if timer:
            timer.start()
        try:
            _, status, usage = os.wait4(p.pid, 0)
        finally:
            if timer:
                timer.cancel()
        p.returncode = code = os.waitstatus_to_exitcode(status)
        fo.seek(0)
        fe.seek(0)
        out, err = fo.read(), fe.read()
    if killed.is_set() and code == -signal.SIGKILL:
        raise subprocess.TimeoutExpired(cmd, timeout, out, err)
    return code, out, err, usage.ru_maxrss / 1024.0


def run_isph(args, name, run_dir, *, petsc=(), ranks=1, reuse_dir=None, timeout=None, env=None,
             check=True):
    """``isph-petsc run ARGS PETSC --output RUN_DIR/NAME.h5 --quiet`` from the repository root
    (under ``mpirun -n RANKS --oversubscribe`` if ranks > 1), unless ``reuse_dir`` already holds
    NAME.summary.json (then that run is read instead). ``env``: variables added to the
    environment. Returns its Run; if it fails and ``check``, raises RunFailed (MpirunNotFound if
    ranks > 1 and mpirun is not installed). A run longer than ``timeout`` seconds is killed
    (subprocess.TimeoutExpired)."""
    if reuse_dir and os.path.exists(os.path.join(reuse_dir, name + ".summary.json")):
        with open(os.path.join(reuse_dir, name + ".summary.json")) as f:
            return Run(json.load(f), os.path.join(reuse_dir, name + ".h5"), 0, "", None, 0.0, None)
    out = os.path.join(run_dir, name + ".h5")
    cmd = CLI + ["run", *args, *petsc, "--output", out, "--quiet"]
    if ranks > 1:
        mpirun = shutil.which("mpirun")
        if mpirun is None:
            run = Run(None, out, None, "mpirun not found", cmd, 0.0, None)
            if check:
                raise MpirunNotFound(run)
            return run
        cmd = [mpirun, "-n", str(ranks), "--oversubscribe"] + cmd
    base = mpirun_env() if ranks > 1 else (dict(os.environ) if env else None)
    t0 = time.perf_counter()
    code, stdout, stderr, rss = _spawn(cmd, {**base, **env} if env else base, timeout)
    elapsed = time.perf_counter() - t0
    summary = None
    if code == 0:
        with open(os.path.splitext(out)[0] + ".summary.json") as f:
            summary = json.load(f)
    run = Run(summary, out, code, stderr + stdout if ranks > 1 else stderr, cmd, elapsed, rss)
    if code != 0 and check:
        raise RunFailed(run)
    return run


def plot(h5, out_dir):
    """``isph-petsc plot H5 --out OUT_DIR``: the figures it wrote (the paths it printed), or
    None if it failed."""
    p = subprocess.run(CLI + ["plot", h5, "--out", out_dir], cwd=ROOT, capture_output=True,
                       text=True)
    if p.returncode:
        return None
    return [s.strip() for s in p.stdout.splitlines() if s.strip().endswith(".png")]


# ---------------------------------------------------------------------------------- writing
def md_table(header, rows):
    """A markdown table (no final newline): the header row, the ``|---|`` rule and a line per
    row; a cell is ``str()`` of its value between single spaces, None a blank cell."""
    def line(cells):
        """One row of the table."""
        return "|" + "|".join(" " if c is None else f" {c} " for c in cells) + "|"
    return "\n".join([line(header), "|" + "---|" * len(header)] + [line(r) for r in rows])


def bench_provenance():
    """The provenance of this benchmark run (the driver's command line; each run's own summary
    holds its PETSc options and ranks)."""
    from isph_petsc.provenance import git_state, provenance
    prov = provenance(ranks=1, petsc_options="(per run: see each run's summary)")
    prov.update(git_state(ROOT))       # the checkout the benchmark ran from
    return prov


def provenance_line(prov):
    """The first line of a generated markdown file: the commit, date, CPU and command."""
    from isph_petsc.provenance import describe
    return f"_Generated by {describe(prov)}._\n\n"


def write_json(path, data, prov=None):
    """``data`` (a dict) with its "provenance" entry, to ``path`` (written whole, then renamed)."""
    prov = prov or bench_provenance()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump({**data, "provenance": prov}, f, indent=1)
    os.replace(tmp, path)


def write_md(path, md, prov=None):
    """The markdown ``md`` to ``path`` after a first line naming the commit, date and command."""
    prov = prov or bench_provenance()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as f:
        f.write(provenance_line(prov) + md)


def stamp(fig, prov=None):
    """A footer on a matplotlib figure naming the commit and date it was made at."""
    prov = prov or bench_provenance()
    dirty = " (dirty)" if prov.get("dirty") else ""
    fig.text(0.995, 0.003, f"isph_petsc {prov['commit'][:10]}{dirty} {prov['date'][:10]}",
             ha="right", va="bottom", fontsize=6, color="0.5")


def write_results(out, stem, data, md):
    """OUT/STEM.json (``data``) and OUT/STEM.md (``md``, also printed), one provenance for both."""
    prov = bench_provenance()
    write_json(os.path.join(out, stem + ".json"), data, prov)
    write_md(os.path.join(out, stem + ".md"), md, prov)
    print(md)
