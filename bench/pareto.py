"""Run time against error (issue 6, item 1): resolution x Krylov method x preconditioner x rtol
on four problems, with the Pareto front of each and the recommended default solver.

Problems and their error measures:

* ``still_water`` - hydrostatic tank on the seed's lattice, the initial pressure solve
  (``--t-end 0``). With quadratic MLS the discrete solution is exactly hydrostatic
  (isph_r_method.md 3 and 7), so the error max|p - rho g (h - y)| / (rho g h) is the solver's alone.
* ``manufactured`` - p = sin(pi x) sin(pi y) on a 20 %-jittered cloud (isph_petsc.manufactured);
  the rms error against the exact p is discretisation plus solver error.
* ``dam_break_a`` - surge front against Martin & Moyce (shift 0.15 in T, T < 3): the largest
  relative deviation, the field's measure (../shared/data/README.md).
* ``dam_break_b`` - right-wall pressure against Buchner (2002): the relative error of the
  quasi-static plateau (mean over t sqrt(g/h) in 3.5-5.5), the field's measure; the impact time
  is reported beside it.

Time: for the dam breaks, the run's wall time from its summary (interpreter start excluded), so
resolution and solver are weighed on one axis. For still water, whose error is the solver's
alone, the solver time (matrix build, PC set-up and Krylov solve; the rest of the run is the same
for every configuration). For the manufactured problem, neighbour search + row assembly + solve
in this process with the kernels compiled, the minimum of 3 repetitions. Every configuration runs with ``-isph_no_direct_fallback``: a Krylov solve that
fails ends the run and the configuration is reported as failed, instead of being rescued by the
LU fallback a user run would take. One configuration runs at a time.

    python bench/pareto.py             # the full sweep (about an hour on 2 cores)
    python bench/pareto.py --quick     # a subset on small problems (about 2.5 minutes here)
    python bench/pareto.py --only dam_break_b --merge   # redo one problem, keep the others

Writes bench/results/pareto{,_quick}.{json,md} and pareto{,_quick}.png.
"""
import itertools
import json
import math
import os
import re
import tempfile
import time

import numpy as np

from harness import arg_parser, md_table, run_isph, stamp, write_results

KSPS = ("cgs", "bcgs", "gmres")
PCS = {"jacobi": ("-pc_type", "jacobi"), "ilu": ("-pc_type", "ilu"),
       "boomeramg": ("-pc_type", "hypre", "-pc_hypre_type", "boomeramg"),
       "gamg": ("-pc_type", "gamg")}
RTOLS = (1e-4, 1e-6, 1e-8)
DEFAULT = ("gmres", "ilu", 1e-6)          # the CLI's default (pressure.DEFAULTS)

# resolutions (full, quick) and what each means
PROBLEMS = {
    "still_water": {"res": ([50, 100, 200], [20, 40]), "what": "ny (particles over the depth)"},
    "manufactured": {"res": ([40, 80, 160], [20, 40]), "what": "n (dx = 1/n)"},
    "dam_break_a": {"res": ([40, 60], [10]), "what": "columns across the water column"},
    "dam_break_b": {"res": ([40], [10]), "what": "rows over the column height"},
}
# still water's error is the solver's alone (resolution cannot lower it), so its fronts are per
# resolution: which solver is best at a given size
FRONT_PER_RESOLUTION = {"still_water"}
TIME_AXIS = {"still_water": "solver_time_s", "manufactured": "wall_time_s",
             "dam_break_a": "wall_time_s", "dam_break_b": "wall_time_s"}
TIME_LABEL = {"solver_time_s": "solver time (matrix + PC set-up + KSP) [s]",
              "wall_time_s": "wall time [s]"}
REPEATS_MANUFACTURED = 3
L_A, H_B = 0.05715, 0.6
QUICK_T_END_B = 4.0 * math.sqrt(H_B / 9.81)   # s: t sqrt(g/h) = 4, into the plateau (quick only)


def petsc_options(ksp, pc, rtol):
    """The configuration as PETSc options {key: value}."""
    pc_opts = PCS[pc]
    opts = {"ksp_type": ksp, **{pc_opts[i][1:]: pc_opts[i + 1] for i in range(0, len(pc_opts), 2)},
            "ksp_rtol": f"{rtol:g}", "isph_no_direct_fallback": "1"}
    return opts


def petsc_args(ksp, pc, rtol):
    """The configuration as command-line PETSc options."""
    return [t for k, v in petsc_options(ksp, pc, rtol).items() for t in ("-" + k, v)]


def cli_args(problem, n, quick):
    """The ``isph-petsc run`` arguments of a problem at resolution ``n``."""
    if problem == "still_water":
        return ["still_water", "--ny", str(n), "--t-end", "0"]
    preset = problem[-1]
    dx = (L_A if preset == "a" else H_B) / n
    args = ["dam_break", "--preset", preset, "--dx", repr(dx), "--checkpoint-interval", "0"]
    if quick and preset == "b":
        args += ["--t-end", repr(QUICK_T_END_B)]
    if quick and preset == "a":
        args += ["--t-end", "0.05"]
    return args


def error_of(problem, s):
    """(the problem's error measure, extra figures) from a run's summary."""
    m = s["metrics"]
    if problem == "still_water":
        return m["p_error_max_rel"], {}
    if problem == "dam_break_a":
        return m.get("front_error_max_rel", math.nan), {}
    return abs(m.get("plateau_diff_rel", math.nan)), {"impact_time_diff": m.get("impact_time_diff")}


def run_cli(problem, n, ksp, pc, rtol, work, quick):
    """One configuration through the command line: its row (error, times, iterations), or
    "failed" with the last line of its error."""
    args = cli_args(problem, n, quick) + petsc_args(ksp, pc, rtol)
    run = run_isph(args, "run", work, check=False)
    for f in os.listdir(work):        # the outputs are not kept: the summary has the figures
        os.remove(os.path.join(work, f))
    row = {"command": "isph-petsc run " + " ".join(args)}
    s, err = run.summary, run.stderr
    if s is None:
        row["failed"] = (err.strip().splitlines() or ["exit %d" % run.returncode])[-1][:300]
        return row
    st = s["stage_times_s"]
    err, extra = error_of(problem, s)
    row.update(error=err, wall_time_s=s["wall_time_s"],
               solver_time_s=st.get("ksp_solve", 0.0) + st.get("petsc_assembly", 0.0),
               iterations_mean=s["solver"]["iterations_mean"], steps=s["steps"],
               n_fluid=s["n_fluid"], **extra)
    return row


class Manufactured:
    """The manufactured problem in this process: one PressureSolver per configuration, made from
    the PETSc options database as the command line would set it."""

    def __init__(self):
        """PETSc in this process and the kernels compiled."""
        from isph_petsc.petsc_setup import init_petsc
        self.PETSc = init_petsc([])
        from isph_petsc import manufactured
        from isph_petsc.pressure_system import Numerics
        self.m, self.numerics = manufactured, Numerics()
        self.run(20, "gmres", "ilu", 1e-6)        # compiles the kernels outside the timings

    def run(self, n, ksp, pc, rtol):
        """One configuration: its row (rms error, minimum times over the repetitions), or
        "failed"."""
        from isph_petsc.pressure import PressureSolver, PressureSolveError
        opts = self.PETSc.Options()
        given = petsc_options(ksp, pc, rtol)
        for k, v in given.items():
            opts[k] = v
        try:
            wall, solver_s = math.inf, math.inf
            for _ in range(REPEATS_MANUFACTURED):
                solver = PressureSolver()
                t0 = time.perf_counter()
                try:
                    rms, mx, stats = self.m.solve(n, self.numerics, solver, jitter=0.2)
                    wall = min(wall, time.perf_counter() - t0)
                except PressureSolveError as e:
                    return {"failed": str(e)[:300]}
                finally:
                    solver.destroy()
                solver_s = min(solver_s, stats.setup_time_s + stats.solve_time_s)
        finally:
            for k in given:
                opts.delValue(k)
        return {"command": f"manufactured.solve({n}, jitter=0.2) " + " ".join(petsc_args(ksp, pc, rtol)),
                "error": rms, "error_max": mx, "wall_time_s": wall,
                "solver_time_s": solver_s,
                "iterations_mean": stats.iterations, "steps": 1, "n_fluid": (n - 1) ** 2}


def pareto_front(rows, t="wall_time_s"):
    """Indices of the rows no other row beats in both time ``t`` and error (failed rows
    excluded)."""
    ok = [i for i, r in enumerate(rows) if "error" in r and np.isfinite(r["error"])]
    ok.sort(key=lambda i: (rows[i][t], rows[i]["error"]))
    front, best = [], math.inf
    for i in ok:
        if rows[i]["error"] < best:
            front.append(i)
            best = rows[i]["error"]
    return front


def label(r):
    """A row's configuration in words."""
    return f"{r['ksp']}+{r['pc']} rtol {r['rtol']:g}"


def summarise(rows, t):
    """Per-solver aggregates over a problem's resolutions: time relative to the default
    configuration at the same resolution and rtol, and failures."""
    by = {}
    for r in rows:
        by.setdefault((r["ksp"], r["pc"]), []).append(r)
    ref = {(r["n"], r["rtol"]): r for r in rows
           if (r["ksp"], r["pc"]) == DEFAULT[:2] and "error" in r}
    out = {}
    for key, rs in by.items():
        ratios = [r[t] / ref[(r["n"], r["rtol"])][t] for r in rs
                  if "error" in r and (r["n"], r["rtol"]) in ref]
        out["+".join(key)] = {"failed": sum("failed" in r for r in rs), "runs": len(rs),
                              "time_vs_default_geomean": float(np.exp(np.mean(np.log(ratios))))
                              if ratios else math.nan}
    return out


FAILURE = re.compile(r"(?:at step (\d+), t = ([0-9.e+-]+) s|at t = 0)?,? ?did not converge: (\w+) "
                     r"after (\d+) iterations")


def short_failure(text):
    """'step S (t = T s): REASON after N its' from the CLI's error message."""
    m = FAILURE.search(text)
    if not m:
        return text[:90]
    where = f"step {m.group(1)} (t = {float(m.group(2)):.3g} s)" if m.group(1) else "t = 0"
    return f"{where}: {m.group(3)} after {m.group(4)} its"


def fmt(v, f):
    """``v`` formatted with ``f``, "-" if None or not finite."""
    return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else f.format(v)


def tables(res, quick):
    """The sweep's markdown: the overview, then per problem its runs, the error spread and the
    per-solver aggregates."""
    L = [f"# Run time against error (issue 6, item 1){' - quick subset' if quick else ''}", "",
         "Regenerate with `python bench/pareto.py" + (" --quick" if quick else "") + "`. "
         "One configuration at a time on this 2-core machine; every run with "
         "`-isph_no_direct_fallback` (a failed Krylov solve ends the run). wall = the run's wall "
         "time (summary `wall_time_s`); solver = matrix build + PC set-up + Krylov solve. "
         "Bold rows are on the Pareto front (no other run is both faster and more accurate)."
         + (f" {res['note']}" if res.get("note") else ""), ""]
    L += ["## All problems: each solver's failures, time against GMRES+ILU and Pareto points", "",
          overview_table(res["problems"]), ""]
    for problem, d in res["problems"].items():
        rows = d["rows"]
        L += [f"## {problem}: {d['error_measure']}", "",
              f"Resolution: {PROBLEMS[problem]['what']}. Pareto front"
              f"{' (one per resolution: the error is the solver alone)' if d.get('front_per_resolution') else ''} over "
              f"{TIME_LABEL[d['time_axis']]}. Figure: `{d['figure']}`.", "",
              rows_table(rows, set(d["front"]))]
        spread = []
        for n in sorted({r["n"] for r in rows}):
            e = np.array([r["error"] for r in rows if r["n"] == n and "error" in r])
            e = e[np.isfinite(e)]
            if e.size:
                spread.append(f"{n}: {e.min():.3g} / {np.median(e):.3g} / {e.max():.3g} "
                              f"({e.size} runs)")
        L += ["", "Error over the converged runs, min / median / max, by resolution: "
              + "; ".join(spread) + "."]
        L += ["", "Per solver over all resolutions and tolerances (time relative to GMRES+ILU at "
              "the same resolution and rtol, geometric mean):", "",
              md_table(["solver", "runs", "failed", "time / GMRES+ILU"],
                       [[k, v["runs"], v["failed"], fmt(v["time_vs_default_geomean"], "{:.2f}")]
                        for k, v in sorted(d["per_solver"].items(),
                                           key=lambda kv: kv[1]["time_vs_default_geomean"])]),
              ""]
    return "\n".join(L) + "\n"


def overview_table(problems):
    """Per solver and problem: failures, time against GMRES+ILU and points on the front."""
    rows = []
    for k in sorted({k for d in problems.values() for k in d["per_solver"]}):
        cells = []
        for d in problems.values():
            v = d["per_solver"].get(k)
            on = sum(1 for i in d["front"] if "+".join((d["rows"][i]["ksp"], d["rows"][i]["pc"])) == k)
            cells.append("-" if v is None else f"{v['failed']}/{v['runs']} failed, "
                         f"x{fmt(v['time_vs_default_geomean'], '{:.2f}')}, {on} on front")
        rows.append([k, *cells])
    return md_table(["solver", *problems], rows)


def rows_table(rows, front):
    """A problem's runs, those on the Pareto front (indices ``front``) in bold."""
    out = []
    for i, r in enumerate(rows):
        b = "**" if i in front else ""
        if "failed" in r:
            out.append([r["n"], r["ksp"], r["pc"], f"{r['rtol']:g}",
                        f"failed: {short_failure(r['failed'])}", None, None, None, None])
            continue
        out.append([f"{b}{r['n']}{b}", f"{b}{r['ksp']}{b}", f"{b}{r['pc']}{b}", f"{r['rtol']:g}",
                    fmt(r["error"], "{:.3g}"), f"{r['wall_time_s']:.2f}",
                    f"{r['solver_time_s']:.2f}", f"{r['iterations_mean']:.1f}", r["steps"]])
    return md_table(["res", "ksp", "pc", "rtol", "error", "wall [s]", "solver [s]", "its/solve",
                     "steps"], out)


def figure(problem, d, path):
    """Error against time of every run of a problem, with its Pareto front, to ``path``."""
    t = d["time_axis"]
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = d["rows"]
    colours = {"jacobi": "tab:orange", "ilu": "tab:blue", "boomeramg": "tab:green", "gamg": "tab:red"}
    markers = {"cgs": "s", "bcgs": "^", "gmres": "o"}
    res = sorted({r["n"] for r in rows})
    sizes = {n: 25 + 45 * k for k, n in enumerate(res)}
    fig, ax = plt.subplots(figsize=(7.5, 5))
    for r in rows:
        if "error" not in r or not np.isfinite(r["error"]) or r["error"] <= 0:
            continue
        ax.scatter(r[t], r["error"], c=colours[r["pc"]], marker=markers[r["ksp"]],
                   s=sizes[r["n"]], alpha=0.35 + 0.2 * math.log10(1e-3 / r["rtol"]) / 5, lw=0)
    fr = [rows[i] for i in d["front"] if rows[i]["error"] > 0]
    groups = [[r for r in fr if r["n"] == n] for n in res] if d.get("front_per_resolution") else [fr]
    for k, g in enumerate(groups):
        g = sorted(g, key=lambda r: r[t])
        ax.plot([r[t] for r in g], [r["error"] for r in g], "k-", lw=1, drawstyle="steps-post",
                label=("Pareto front per resolution" if d.get("front_per_resolution")
                       else "Pareto front") if k == 0 else None)
    for r in fr:
        ax.annotate(f"{r['n']} {r['ksp']}+{r['pc']} {r['rtol']:g}", (r[t], r["error"]),
                    fontsize=6, xytext=(3, 3), textcoords="offset points")
    for pc, c in colours.items():
        ax.scatter([], [], c=c, marker="o", label=pc)
    for k, m in markers.items():
        ax.scatter([], [], c="0.4", marker=m, label=k)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(TIME_LABEL[t])
    ax.set_ylabel(d["error_measure"])
    ax.set_title(f"{problem}: marker size = resolution {res}")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    stamp(fig)
    fig.savefig(path, dpi=110)
    plt.close(fig)


MEASURES = {"still_water": "max |p - p_hydrostatic| / (rho g h)",
            "manufactured": "rms |p - p_exact| (jitter 0.2)",
            "dam_break_a": "max rel. front error vs Martin & Moyce, T < 3",
            "dam_break_b": "|plateau mean / record - 1| vs Buchner"}


def main(argv=None):
    """The sweep over the chosen problems, published after each one."""
    ap = arg_parser(__doc__)
    ap.add_argument("--only", nargs="+", choices=list(PROBLEMS), default=list(PROBLEMS))
    ap.add_argument("--merge", action="store_true", help="keep the other problems of the "
                    "existing JSON")
    ap.add_argument("--redo-failed", action="store_true", help="with --merge: keep the existing "
                    "rows that ran and rerun only the failed ones (e.g. after a fix)")
    ap.add_argument("--note", default="", help="a sentence for the table's header (e.g. the "
                    "machine's load during the sweep)")
    a = ap.parse_args(argv)
    stem = "pareto_quick" if a.quick else "pareto"
    if a.quick:
        ksps, pcs, rtols = ("cgs", "gmres"), ("jacobi", "ilu", "boomeramg"), (1e-4, 1e-8)
    else:
        ksps, pcs, rtols = KSPS, tuple(PCS), RTOLS
    res = {"problems": {}}
    path = os.path.join(a.out, stem + ".json")
    if a.merge and os.path.exists(path):
        with open(path) as f:
            res = json.load(f)
    import platform
    if a.note:
        res["note"] = a.note
    res["machine"] = {"platform": platform.platform(), "cpus": os.cpu_count(),
                      "date": time.strftime("%Y-%m-%d")}
    mfg = None
    with tempfile.TemporaryDirectory() as work:
        for problem in a.only:
            rows = []
            res_list = PROBLEMS[problem]["res"][1 if a.quick else 0]
            old = {(r["n"], r["ksp"], r["pc"], r["rtol"]): r
                   for r in res["problems"].get(problem, {}).get("rows", []) if "failed" not in r}
            for n, ksp, pc, rtol in itertools.product(res_list, ksps, pcs, rtols):
                if a.redo_failed and (n, ksp, pc, rtol) in old:
                    rows.append(old[(n, ksp, pc, rtol)])
                    continue
                if problem == "manufactured":
                    mfg = mfg or Manufactured()
                    row = mfg.run(n, ksp, pc, rtol)
                else:
                    row = run_cli(problem, n, ksp, pc, rtol, work, a.quick)
                row.update(n=n, ksp=ksp, pc=pc, rtol=rtol)
                rows.append(row)
                print(f"{problem} {n} {label(row)}: " + (f"failed ({row['failed'][:80]})"
                      if "failed" in row else f"error {row['error']:.3g}, {row['wall_time_s']:.2f} s, "
                      f"{row['iterations_mean']:.1f} its"), flush=True)
            res["problems"][problem] = {"rows": rows}
            publish(res, stem, a.out, a.quick)


def publish(res, stem, out, quick):
    """Fronts, per-solver figures, plots and tables of every problem in ``res`` (also those
    merged from an earlier sweep), from their rows."""
    os.makedirs(out, exist_ok=True)
    for problem, d in res["problems"].items():
        d.update(error_measure=MEASURES[problem], figure=f"{stem}_{problem}.png",
                 time_axis=TIME_AXIS[problem])
        if problem in FRONT_PER_RESOLUTION:
            d["front"] = sorted(i for n in {r["n"] for r in d["rows"]}
                                for i in pareto_front([r if r["n"] == n else {} for r in d["rows"]],
                                                      d["time_axis"]))
        else:
            d["front"] = pareto_front(d["rows"], d["time_axis"])
        d["front_per_resolution"] = problem in FRONT_PER_RESOLUTION
        d["per_solver"] = summarise(d["rows"], d["time_axis"])
        figure(problem, d, os.path.join(out, d["figure"]))
    write_results(out, stem, res, tables(res, quick))


if __name__ == "__main__":
    main()
