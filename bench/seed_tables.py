"""The seed's Tables 5 and 7-9 on our code, side by side with the seed's numbers (issue 6, item 2).

* Table 5 (iterations and solve time per method and preconditioner, still water Ny = 50) comes
  from ``bench/results/solver_study.json`` (``python bench/solver_study.py`` measures it); here
  it gets the GMRES/BiCGStab and GMRES/CGS time ratios next to the seed's.
* Tables 7-9 (total run time per case and particle number): every run is the case's default
  command with ``-ksp_type gmres|bcgs|cgs`` (preconditioner ILU(0), rtol 1e-6, both defaults),
  one run at a time, timed by its summary's ``wall_time_s``. The seed's times are serial on a
  Xeon E5-2665 (2.4 GHz); ours on this machine, so compare ratios and slopes, not seconds.
* Why the rankings differ: the still-water solve at Ny = 50 with GMRES restart lengths 30 / 100 /
  200 (unpreconditioned and Jacobi), and ILU with and without row equilibration.

    python bench/seed_tables.py                      # every run (about 1.5 hours, one core)
    python bench/seed_tables.py --only dam_break     # one case
    python bench/seed_tables.py --from-dir DIR       # reuse runs already in DIR (NAME.summary.json)
    python bench/seed_tables.py --quick              # dam break 10x20 to t sqrt(g/h) = 1 (< 1 min)

Writes bench/results/seed_tables{,_quick}.{json,md}.
"""
import json
import math
import os
import re
import tempfile

import numpy as np

from harness import RESULTS, arg_parser, md_table, run_isph, write_results

KSPS = ("gmres", "bcgs", "cgs")
NAMES = {"gmres": "GMRES", "bcgs": "BiCGStab", "cgs": "CGS"}

# seed Tables 7-9: total CPU time [s] by particle number (isph_r_method.md 8)
SEED = {
    "dam_break": {3200: (305.8, 343.6, 375.2), 7200: (709.4, 804.1, 950.2),
                  12800: (1328.3, 1602.2, 1910.2), 20000: (2082.2, 2987.7, 3289.2)},
    "sloshing": {2000: (564.3, 760.2, 910.6), 4500: (1853.7, 2511.3, 3010.3),
                 8000: (3006.2, 4504.9, 5101.2), 12500: (4534.5, 7030.6, 8103.3)},
    "solitary_wave": {9185: (2048.2, 3232.3, 3638.9), 16333: (4449.0, 6335.4, 7835.4),
                      25525: (7075.2, 9895.7, 10897.9), 36760: (10289.9, 14189.1, 17188.6)},
}
SEED_TABLE = {"dam_break": "Table 7", "sloshing": "Table 8", "solitary_wave": "Table 9"}
# our runs: (name, command arguments, the seed's N it stands for)
RUNS = {
    "dam_break": [(f"dam_break_{n}", ["dam_break", "--preset", "b", "--dx", repr(0.6 / n)], N)
                  for n, N in ((40, 3200), (60, 7200), (80, 12800), (100, 20000))],
    "sloshing": [("sloshing_20", ["sloshing", "--ny", "20"], 2000)],
    "solitary_wave": [("solitary_wave_18", ["solitary_wave", "--ny", "18"], 9185)],
}
# GMRES-only runs at the other sizes, published by bench/moving_boundaries_study.py
MOVING = {"sloshing": {"30": 4500, "40": 8000, "50": 12500},
          "solitary_wave": {"25": 16333, "37": 36760}}
QUICK = {"dam_break": [("dam_break_10", ["dam_break", "--preset", "b", "--dx", "0.06",
                                         "--t-end", "0.25"], None)]}


def run(name, args, ksp, work, from_dir):
    """One run with ``-ksp_type KSP`` (or read from ``from_dir``): its row, or "failed"."""
    args = [*args, "-ksp_type", ksp]
    command = "isph-petsc run " + " ".join(args)
    run = run_isph(args, f"{name}_{ksp}", work, reuse_dir=from_dir, check=False)
    if run.summary is None:
        return {"command": command, "failed": run.stderr.strip()[-300:]}
    return row_of(run.summary, command)


def row_of(s, command, source="seed_tables runs"):
    """A row of Tables 7-9 from a run's summary."""
    ts = s.get("time_stepping", {})
    lost = ts.get("lost_particles", 0)
    return {"command": command, "wall_time_s": s["wall_time_s"], "steps": s["steps"],
            "n_fluid_initial": s["n_fluid"] + lost, "lost": lost,
            "ksp_solve_s": s["stage_times_s"].get("ksp_solve", 0.0),
            "iterations_mean": s["solver"]["iterations_mean"],
            "fallbacks": s["solver"].get("direct_fallbacks", 0), "source": source}


def moving_rows():
    """GMRES rows at the sizes the solver comparison did not run, from the moving-boundaries
    study (its commit's code; same defaults)."""
    path = os.path.join(RESULTS, "moving_boundaries.json")
    out = {}
    if not os.path.exists(path):
        return out
    with open(path) as f:
        runs = json.load(f)["runs"]
    for r in runs:
        case, args = r["case"], r["args"]
        if case in MOVING and len(args) == 2 and args[0] == "--ny" and args[1] in MOVING[case]:
            if r["returncode"] == 0:
                out.setdefault(case, []).append((MOVING[case][args[1]], row_of(
                    r["summary"], r["command"], "moving_boundaries.json (two runs at a time, "
                    "earlier commit)")))
    return out


def slope(Ns, Ts):
    """The slope of log T against log N (NaN with fewer than two points)."""
    if len(Ns) < 2:
        return math.nan
    return float(np.polyfit(np.log(Ns), np.log(Ts), 1)[0])


def table5_ratios():
    """Table 5's GMRES/BiCGStab and GMRES/CGS solve-time ratios, ours (from
    bench/results/solver_study.json) and the seed's; None without that file."""
    path = os.path.join(RESULTS, "solver_study.json")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        d = json.load(f)
    out = []
    for pc in ("none", "jacobi", "ilu"):
        ours = {r["ksp"]: r["solve_time_min_s"] for r in d["table5"] if r["pc"] == pc}
        seed = {k: v[1] for k, v in d["seed"]["table5"][pc].items()}
        if all(k in ours for k in KSPS):
            out.append({"pc": pc, "ours": (ours["gmres"] / ours["bcgs"], ours["gmres"] / ours["cgs"]),
                        "seed": (seed["gmres"] / seed["bcgs"], seed["gmres"] / seed["cgs"])})
    return out


def explain(work, quick):
    """Still water, one solve: GMRES restart length, and row equilibration under ILU."""
    ny = "20" if quick else "50"
    rows = []
    variants = [("gmres", "none", ["-ksp_gmres_restart", r], f"GMRES({r})") for r in ("30", "100", "200")]
    variants += [("gmres", "jacobi", ["-ksp_gmres_restart", r], f"GMRES({r})") for r in ("30", "100", "200")]
    variants += [(k, "ilu", ["--equilibrate", e], f"{NAMES[k]}, equilibrate {e}")
                 for e in ("true", "false") for k in KSPS]
    variants += [(k, "none", ["--equilibrate", "false"], f"{NAMES[k]}, equilibrate false")
                 for k in KSPS]
    for ksp, pc, extra, what in variants:
        args = ["still_water", "--ny", ny, "--t-end", "0", "-ksp_type", ksp, "-pc_type", pc,
                *extra, "-isph_no_direct_fallback"]
        run = run_isph(args, "sw", work, check=False)
        s, err = run.summary, run.stderr
        row = {"what": what, "pc": pc, "command": "isph-petsc run " + " ".join(args)}
        if s is None:
            m = re.search(r"did not converge: (\w+) after (\d+) iterations", err)
            row["failed"] = f"{m.group(1)} after {m.group(2)} its" if m else err.strip()[-200:]
        else:
            row.update(iterations=s["solver"]["iterations_mean"],
                       solve_s=s["stage_times_s"]["ksp_solve"],
                       error=s["metrics"]["p_error_max_rel"])
        rows.append(row)
    return rows


def fmt(v, f="{:.0f}"):
    """``v`` formatted with ``f``, "-" if None or not finite."""
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f.format(v)


def tables(res, quick):
    """The markdown: Table 5's ratios, Tables 7-9 with their slopes, and the explaining runs."""
    L = ["# The seed's Tables 5 and 7-9 on isph_petsc (issue 6, item 2)" + (" - quick" if quick else ""),
         "", "Regenerate with `python bench/seed_tables.py" + (" --quick" if quick else "") + "`. "
         "Our times: wall seconds on this 2-core machine, one core per run (the run's summary "
         "`wall_time_s`); the seed's: total CPU seconds, serial, Xeon E5-2665 2.4 GHz. Every run "
         "is the case's default command with `-ksp_type` set (ILU(0), rtol 1e-6)."
         + (f" {res['note']}" if res.get("note") else ""), ""]
    t5 = res.get("table5")
    if t5:
        L += ["## Table 5: solve time ratios (still water, Ny = 50, from solver_study.json)", "",
              md_table(["PC", "ours GMRES/BiCGStab", "ours GMRES/CGS", "seed GMRES/BiCGStab",
                        "seed GMRES/CGS"],
                       [[r["pc"], f"{r['ours'][0]:.2f}", f"{r['ours'][1]:.2f}",
                         f"{r['seed'][0]:.2f}", f"{r['seed'][1]:.2f}"] for r in t5]), ""]
    for case, rows in res["cases"].items():
        L += [f"## {SEED_TABLE[case]}: {case}, total run time", "", case_table(case, rows)]
        sl = res["slopes"].get(case)
        if sl:
            L += ["", f"Slope of log T against log N, GMRES: ours {fmt(sl['ours'], '{:.2f}')} "
                  f"(N = {', '.join(str(n) for n in sl['N_ours'])}; per step "
                  f"{fmt(sl['ours_per_step'], '{:.2f}')}, steps {fmt(sl['steps_slope'], '{:.2f}')}), "
                  f"seed {sl['seed']:.2f}."]
        L.append("")
    ex = res.get("explain")
    if ex:
        cells = [[r["what"], r["pc"], f"failed: {r['failed'][-80:]}", None, None] if "failed" in r
                 else [r["what"], r["pc"], f"{r['iterations']:.0f}", f"{r['solve_s']:.4f}",
                       f"{r['error']:.2e}"] for r in ex]
        L += ["## Why the rankings differ: restart length and row scaling (still water, one solve)",
              "", md_table(["variant", "PC", "iterations", "solve [s]", "max rel. error"], cells),
              ""]
    return "\n".join(L) + "\n"


def case_table(case, rows):
    """One of Tables 7-9: per particle number our three methods' times and ratios, the seed's."""
    cells = []
    for r in rows:
        o = r["ours"]
        t = [o.get(k, {}).get("wall_time_s") for k in KSPS]
        it = [o.get(k, {}).get("iterations_mean") for k in KSPS]
        seed = SEED[case].get(r["N"]) if r["N"] else None
        ratio = (f"{t[0] / t[1]:.2f}, {t[0] / t[2]:.2f}" if all(t) else "-")
        ks = [o.get(k, {}).get("ksp_solve_s") for k in KSPS]
        kratio = (f"{ks[0] / ks[1]:.2f}, {ks[0] / ks[2]:.2f}" if all(ks) else "-")
        sratio = f"{seed[0] / seed[1]:.2f}, {seed[0] / seed[2]:.2f}" if seed else "-"
        any_o = next(iter(o.values()), {})
        fb = "/".join(str(o.get(k, {}).get("fallbacks", "-")) for k in KSPS)
        lost = "/".join(str(o.get(k, {}).get("lost", "-")) for k in KSPS)
        cells.append([f"{r['N'] or '-'} / {any_o.get('n_fluid_initial', '-')}", fmt(t[0]),
                      fmt(t[1]), fmt(t[2]), " / ".join(f"{v:.0f}" for v in seed) if seed else "-",
                      ratio, sratio, kratio, " / ".join(fmt(v, "{:.1f}") for v in it),
                      any_o.get("steps", "-"),
                      fmt(1e3 * t[0] / o["gmres"]["steps"] if t[0] else None), lost, fb,
                      any_o.get("source", "-")])
    return md_table(["N seed / ours", "ours GMRES [s]", "ours BiCGStab [s]", "ours CGS [s]",
                     "seed GMRES / BiCGStab / CGS [s]", "ours GMRES/BiCGStab, GMRES/CGS", "seed",
                     "ours, KSP solve only", "its/solve G / B / C", "steps", "GMRES ms/step",
                     "lost", "LU fallbacks", "source"], cells)


def case_rows(case, items, extra, work, from_dir):
    """A case's rows of Tables 7-9: each run with the three methods, plus the GMRES-only rows
    ``extra``, by particle number."""
    rows = []
    for name, args, N in items:
        ours = {}
        for k in KSPS:
            r = run(name, args, k, work, from_dir)
            print(f"{name} {k}: " + (f"failed {r['failed']}" if "failed" in r else
                  f"{r['wall_time_s']:.1f} s, {r['iterations_mean']:.1f} its"), flush=True)
            if "failed" not in r:
                ours[k] = r
        rows.append({"N": N, "ours": ours})
    for N, r in extra:
        rows.append({"N": N, "ours": {"gmres": r}})
    rows.sort(key=lambda r: r["N"] or 0)
    return rows


def slopes(case, rows):
    """The GMRES time's slopes against N, ours (total, per step, steps) and the seed's; None
    with fewer than two sizes."""
    g = [(r["ours"]["gmres"]["n_fluid_initial"], r["ours"]["gmres"]["wall_time_s"],
          r["ours"]["gmres"]["steps"]) for r in rows if "gmres" in r["ours"]]
    if case not in SEED or len(g) < 2:
        return None
    Ns = sorted(SEED[case])
    n_, t_, k_ = (np.array(v, float) for v in zip(*g))
    return {"ours": slope(n_, t_), "N_ours": [int(n) for n in n_],
            "ours_per_step": slope(n_, t_ / k_), "steps_slope": slope(n_, k_),
            "seed": slope(Ns, [SEED[case][n][0] for n in Ns])}


def main(argv=None):
    """Every case's runs (or those of --only), the explaining runs, then the tables."""
    ap = arg_parser(__doc__)
    ap.add_argument("--only", nargs="+", choices=list(RUNS), default=list(RUNS))
    ap.add_argument("--from-dir", default=None)
    ap.add_argument("--note", default="", help="a sentence for the header (e.g. the machine's "
                    "load during the runs)")
    a = ap.parse_args(argv)
    runs = QUICK if a.quick else {c: RUNS[c] for c in a.only}
    res = {"cases": {}, "slopes": {}, "note": a.note}
    res["table5"] = table5_ratios()
    extra = {} if a.quick else moving_rows()
    with tempfile.TemporaryDirectory() as work:
        for case, items in runs.items():
            rows = case_rows(case, items, extra.get(case, []), work, a.from_dir)
            res["cases"][case] = rows
            sl = slopes(case, rows)
            if sl:
                res["slopes"][case] = sl
        res["explain"] = explain(work, a.quick)
    write_results(a.out, "seed_tables_quick" if a.quick else "seed_tables", res, tables(res, a.quick))


if __name__ == "__main__":
    main()
