"""Reproduce the seed paper's solver study (Tables 4-6) on our ISPH_R implementation.

All three tables use the hydrostatic still-water case (one pressure solve at t = 0):

* Table 4 - pressure at the probe, p / (rho g), for Ny = 30, 40, 50 with CGS, BiCGStab and GMRES
  preconditioned by ILU (rtol 1e-6), next to the analytic value h - dy and the seed's values.
* Table 5 - at Ny = 50, iterations, matrix-vector products and KSP solve time for
  {CGS, BiCGStab, GMRES} x {no PC, Jacobi, ILU}; every timing run is repeated and the minimum
  solve time is kept.
* Table 6 - at Ny = 50 with ILU, the effect of the relative tolerance rtol in
  {1e-5, 1e-6, 1e-10, 1e-15} on the probe pressure, the maximum relative pressure error and the
  iteration count.

Every configuration is a separate call of the ``isph-petsc`` command line (run one after the
other); the summary JSON each run writes is the data source. A run that does not converge exits
with status 3 and writes no summary; it is then reported as diverged with PETSc's reason taken
from its stderr.

Run from the repository root::

    .venv/bin/python bench/solver_study.py            # full study (~1 min)
    .venv/bin/python bench/solver_study.py --quick    # smoke test: a subset, one repetition

The tables are printed as markdown and written to ``OUT/solver_study.md``; the raw data (every
run's command line, summary or error, plus machine information) go to ``OUT/solver_study.json``.
OUT is ``bench/results`` unless ``--out`` says otherwise.
"""
import datetime
import platform
import re
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from harness import CLI, arg_parser, md_table, run_isph, write_json, write_md

METHODS = ("cgs", "bcgs", "gmres")
METHOD_NAMES = {"cgs": "CGS", "bcgs": "BiCGStab", "gmres": "GMRES"}
# Matrix-vector products per Krylov iteration (CGS and BiCGStab need two, GMRES one).
MATVECS_PER_IT = {"cgs": 2, "bcgs": 2, "gmres": 1}
PC_NAMES = {"none": "none", "jacobi": "Jacobi", "ilu": "ILU"}

DEFAULT_RTOL = 1e-6
DEFAULT_ATOL = 1e-15  # the CLI's default absolute tolerance, kept throughout
TABLE5_NY = 50
TABLE6_NY = 50

# --- The seed paper's values ---------------------------------------------------------------
SEED_T4 = {  # p_probe / (rho g) by method, for Ny = 30, 40, 50
    "cgs": {30: 0.48355, 40: 0.48855, 50: 0.49026},
    "bcgs": {30: 0.48359, 40: 0.48854, 50: 0.49023},
    "gmres": {30: 0.48345, 40: 0.48777, 50: 0.49012},
}
SEED_T5 = {  # (iterations, solve time in s) by preconditioner and method, Ny = 50
    "none": {"cgs": (163, 0.0223), "bcgs": (151, 0.0211), "gmres": (107, 0.0194)},
    "jacobi": {"cgs": (111, 0.0204), "bcgs": (101, 0.0180), "gmres": (87, 0.0172)},
    "ilu": {"cgs": (56, 0.0189), "bcgs": (45, 0.0171), "gmres": (32, 0.0162)},
}
SEED_T6 = {  # p_probe / (rho g) by method and rtol, Ny = 50, ILU
    "cgs": {1e-5: 0.49031, 1e-6: 0.49027, 1e-10: 0.49026, 1e-15: 0.49026},
    "bcgs": {1e-5: 0.49028, 1e-6: 0.49026, 1e-10: 0.49025, 1e-15: 0.49025},
    "gmres": {1e-5: 0.49013, 1e-6: 0.49012, 1e-10: 0.49012, 1e-15: 0.49012},
}

DIVERGED_RE = re.compile(r"did not converge: (\w+) after (\d+) iterations")


# --- Running the CLI -----------------------------------------------------------------------
class Runner:
    """Runs still-water configurations one at a time in a scratch directory."""

    def __init__(self, workdir):
        """Runs go to ``workdir`` (runNNN.h5 and runNNN.summary.json)."""
        self.workdir = str(workdir)
        self.count = 0

    def run(self, ny, ksp, pc, rtol):
        """One CLI run; returns a record with the command, status and summary (None if failed)."""
        self.count += 1
        tag = f"run{self.count:03d}"
        proc = run_isph(["still_water", "--ny", str(ny)], tag, self.workdir,
                        petsc=["-ksp_type", ksp, "-pc_type", pc, "-ksp_rtol", f"{rtol:g}"],
                        timeout=300, check=False)
        elapsed = proc.elapsed_s
        record = {"ny": ny, "ksp": ksp, "pc": pc, "rtol": rtol,
                  "command": shlex.join(proc.command), "returncode": proc.returncode,
                  "process_time_s": round(elapsed, 4), "stderr": proc.stderr.strip(),
                  "summary": None, "converged": False, "reason": None, "iterations": None}
        if proc.returncode == 0:
            summary = proc.summary
            solver = summary["solver"]
            record.update(summary=summary, converged=bool(solver["all_converged"]),
                          reason=",".join(solver.get("reasons", [])) or None,
                          iterations=int(solver["iterations_max"]))
        else:
            match = DIVERGED_RE.search(proc.stderr)
            if match:
                record.update(reason=match.group(1), iterations=int(match.group(2)))
            else:
                record["reason"] = f"exit {proc.returncode}"
        status = "ok" if record["converged"] else f"FAILED ({record['reason']})"
        print(f"  [{self.count:3d}] ny={ny} {ksp:5s} pc={pc:6s} rtol={rtol:g}: {status}, "
              f"{record['iterations']} its, {elapsed:.2f} s", file=sys.stderr, flush=True)
        return record


# --- Formatting helpers --------------------------------------------------------------------
def metric(record, key):
    """A metric of the run's summary, None if it failed."""
    return record["summary"]["metrics"][key] if record["summary"] else None


def stage(record, key):
    """A stage time of the run's summary, None if it failed."""
    return record["summary"]["stage_times_s"][key] if record["summary"] else None


def fmt(value, spec):
    """``value`` formatted with ``spec``, a dash if None."""
    return "—" if value is None else format(value, spec)


def status_text(record):
    """The "converged" cell: yes, no (with the reason) or DIVERGED (exit non-zero)."""
    if record["converged"]:
        return "yes"
    if record["returncode"] == 0:  # finished but the summary says not converged
        return f"**no** ({record['reason']})"
    return f"**DIVERGED** ({record['reason']})"


def rel_dev(value, exact):
    """|value - exact| / exact, None if value is."""
    return None if value is None else abs(value - exact) / exact


# --- The three tables ----------------------------------------------------------------------
def table4(runner, nys):
    """Table 4: (markdown, records)."""
    records = [runner.run(ny, ksp, "ilu", DEFAULT_RTOL) for ny in nys for ksp in METHODS]
    rows = []
    for r in records:
        ny, ksp = r["ny"], r["ksp"]
        exact = 0.5 - 0.5 / ny  # h - dy for the still-water tank of depth h = 0.5
        ours = metric(r, "p_probe_over_rho_g")
        if r["summary"]:
            exact = metric(r, "p_probe_exact_over_rho_g")
        seed = SEED_T4[ksp][ny]
        rows.append([ny, METHOD_NAMES[ksp], f"{exact:.5f}", fmt(ours, ".5f"), f"{seed:.5f}",
                     fmt(rel_dev(ours, exact), ".2e"), f"{rel_dev(seed, exact):.2e}",
                     fmt(r["iterations"], "d"), status_text(r)])
    header = ["Ny", "Method", "analytic h−dy", "ours p/ρg", "seed p/ρg", "ours rel. dev.",
              "seed rel. dev.", "iterations", "converged"]
    text = (f"### Table 4 — probe pressure p/(ρg), ILU, rtol {DEFAULT_RTOL:g}\n\n"
            + md_table(header, rows)
            + "\n\nRelative deviation = |p − p_exact| / p_exact, with p_exact = h − dy at the probe.")
    return text, records


def table5(runner, pcs, repeats):
    """Table 5: (markdown, the groups of repeated runs)."""
    groups = []
    for pc in pcs:
        for ksp in METHODS:
            reps = [runner.run(TABLE5_NY, ksp, pc, DEFAULT_RTOL) for _ in range(repeats)]
            groups.append({"pc": pc, "ksp": ksp, "runs": reps})
    rows = []
    for g in groups:
        pc, ksp, reps = g["pc"], g["ksp"], g["runs"]
        ok = [r for r in reps if r["summary"]]
        solve = min((stage(r, "ksp_solve") for r in ok), default=None)
        setup = min((stage(r, "petsc_assembly") for r in ok), default=None)
        its = sorted({r["iterations"] for r in reps if r["iterations"] is not None})
        its_text = "/".join(str(i) for i in its) if its else "—"
        matvecs = "/".join(str(i * MATVECS_PER_IT[ksp]) for i in its) if its else "—"
        converged = sum(r["converged"] for r in reps)
        if converged == len(reps):
            status = "yes" if len(reps) == 1 else f"yes ({converged}/{len(reps)})"
        else:
            bad = next(r for r in reps if not r["converged"])
            status = f"**{'DIVERGED' if bad['returncode'] else 'no'}** ({bad['reason']}, " \
                     f"{len(reps) - converged}/{len(reps)})"
        g.update(solve_time_min_s=solve, setup_time_min_s=setup, iterations=its)
        seed_its, seed_time = SEED_T5[pc][ksp]
        rows.append([PC_NAMES[pc], METHOD_NAMES[ksp], its_text, matvecs, fmt(solve, ".4f"),
                     fmt(setup, ".4f"), status, seed_its, seed_its * MATVECS_PER_IT[ksp],
                     f"{seed_time:.4f}"])
    header = ["PC", "Method", "ours its", "ours matvecs", "ours solve [s]", "ours setup [s]",
              "converged", "seed its", "seed matvecs", "seed time [s]"]
    text = (f"### Table 5 — iterations and solve time, Ny = {TABLE5_NY}, rtol {DEFAULT_RTOL:g}\n\n"
            + md_table(header, rows)
            + f"\n\nSolve time is `stage_times_s.ksp_solve`, the minimum over {repeats} "
            f"repetition(s); setup is `stage_times_s.petsc_assembly` (matrix creation plus PC "
            "set-up, e.g. the ILU factorisation), also the minimum. CGS and BiCGStab do 2 "
            "matrix-vector products (and 2 PC applications) per iteration, GMRES 1, so the "
            "matvec columns are 2 × iterations for CGS/BiCGStab and 1 × for GMRES; compare "
            "matvecs, not iterations, across methods. The seed's matvecs are estimated the same "
            "way. PETSc's GMRES restarts every 30 iterations by default (-ksp_gmres_restart), "
            "which matters for the weakly preconditioned runs. Timings are machine-dependent; "
            "compare ratios, not absolute values.")
    return text, groups


def table6(runner, rtols):
    """Table 6: (markdown, records)."""
    records = [runner.run(TABLE6_NY, ksp, "ilu", rtol) for ksp in METHODS for rtol in rtols]
    rows = []
    for r in records:
        ksp, rtol = r["ksp"], r["rtol"]
        exact = metric(r, "p_probe_exact_over_rho_g") or 0.5 - 0.5 / TABLE6_NY
        seed = SEED_T6[ksp][rtol]
        true_res = r["summary"]["solver"]["true_residual_max"] if r["summary"] else None
        ours = metric(r, "p_probe_over_rho_g")
        rows.append([METHOD_NAMES[ksp], f"{rtol:g}", fmt(ours, ".5f"), f"{seed:.5f}",
                     f"{exact:.5f}", fmt(rel_dev(ours, exact), ".2e"),
                     f"{rel_dev(seed, exact):.2e}", fmt(metric(r, "p_error_max_rel"), ".2e"),
                     fmt(r["iterations"], "d"), fmt(true_res, ".2e"),
                     (r["reason"] or "—") if r["converged"] else status_text(r)])
    header = ["Method", "rtol", "ours p/ρg", "seed p/ρg", "analytic", "ours probe rel. dev.",
              "seed probe rel. dev.", "ours max rel. error",
              "iterations", "true residual", "converged reason"]
    text = (f"### Table 6 — effect of rtol, Ny = {TABLE6_NY}, ILU\n\n"
            + md_table(header, rows)
            + f"\n\nThe absolute tolerance is left at its default, atol = {DEFAULT_ATOL:g}, so a "
            "run can also stop on CONVERGED_ATOL; the reason PETSc reported is shown as is. "
            "PETSc's residual test uses the (left-)preconditioned residual norm for these "
            "methods; 'true residual' is ‖b − A x‖₂ computed after the solve. 'max rel. error' "
            "is `metrics.p_error_max_rel`, the largest relative pressure error over the fluid.")
    return text, records


# --- Machine information -------------------------------------------------------------------
def cpu_model():
    """The CPU's model name."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def petsc_version():
    """PETSc's version tuple as a string, from a child process (this one starts no PETSc)."""
    code = ("import petsc4py; petsc4py.init(); from petsc4py import PETSc; "
            "print(PETSc.Sys.getVersion())")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    return proc.stdout.strip() if proc.returncode == 0 else f"unknown ({proc.stderr.strip()})"


def machine_info():
    """Platform, CPU, Python, PETSc and the date."""
    return {"platform": platform.platform(), "cpu_model": cpu_model(),
            "python": platform.python_version(), "petsc_version": petsc_version(),
            "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds")}


# --- Main ----------------------------------------------------------------------------------
def main(argv=None):
    """Tables 4-6, then solver_study.{json,md} in --out."""
    args = arg_parser(__doc__.split("\n\n")[0],
                      quick="smoke test: Ny = 30 for Table 4, ILU only for Table 5, "
                            "rtol 1e-6/1e-10 for Table 6, one repetition").parse_args(argv)
    out = Path(args.out)

    if args.quick:
        nys, pcs, rtols, repeats = (30,), ("ilu",), (1e-6, 1e-10), 1
    else:
        nys, pcs, rtols, repeats = (30, 40, 50), ("none", "jacobi", "ilu"), \
            (1e-5, 1e-6, 1e-10, 1e-15), 3

    cli = shlex.join(CLI)
    info = machine_info()
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="solver_study_") as tmp:
        runner = Runner(tmp)
        t4_text, t4_data = table4(runner, nys)
        t5_text, t5_data = table5(runner, pcs, repeats)
        t6_text, t6_data = table6(runner, rtols)
    total = time.perf_counter() - t_start

    failed = [r for r in t4_data + [r for g in t5_data for r in g["runs"]] + t6_data
              if not r["converged"]]
    mode = "quick (smoke test)" if args.quick else "full"
    header = (f"## Solver study: seed Tables 4–6 on isph_petsc ({mode})\n\n"
              f"- date: {info['date']}\n- platform: {info['platform']}\n"
              f"- CPU: {info['cpu_model']}\n- PETSc: {info['petsc_version']}\n"
              f"- runs: {runner.count}, total wall time {total:.1f} s\n"
              f"- case: still_water (one pressure solve), default atol {DEFAULT_ATOL:g}")
    parts = [header, t4_text, t5_text, t6_text]
    if failed:
        lines = [f"- `{r['command']}` → {r['reason']}: {r['stderr']}" for r in failed]
        parts.append("### Runs that did not converge\n\n" + "\n".join(lines))
    markdown = "\n\n".join(parts) + "\n"
    print(markdown)

    out.mkdir(parents=True, exist_ok=True)
    write_md(str(out / "solver_study.md"), markdown)
    data = {"mode": mode, "machine": info, "cli": cli, "total_wall_time_s": round(total, 3),
            "n_runs": runner.count, "repeats": repeats, "default_rtol": DEFAULT_RTOL,
            "default_atol": DEFAULT_ATOL,
            "seed": {"table4": SEED_T4, "table5": SEED_T5,
                     "table6": {k: {f"{rt:g}": v for rt, v in d.items()}
                                for k, d in SEED_T6.items()}},
            "table4": t4_data, "table5": t5_data, "table6": t6_data}
    write_json(str(out / "solver_study.json"), data)
    print(f"wrote {out / 'solver_study.md'} and {out / 'solver_study.json'} "
          f"({total:.1f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
