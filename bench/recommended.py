"""The recommended default solver on the seed's largest dam break (issue 6 acceptance): dam
break (b) at 100x200 (dx = h/100, 20,000 fluid particles) to t sqrt(g/h) = 8, the default
GMRES(30) + ILU(0) at rtol 1e-6 against BiCGStab + ILU(0) and GMRES + BoomerAMG, one run at a
time, next to the seed's GMRES time (2082.2 s, serial Xeon E5-2665).

    python bench/recommended.py                  # three runs, about 15 min (nothing else running)
    python bench/recommended.py --from-dir DIR   # reuse DIR/NAME.summary.json where present
    python bench/recommended.py --quick          # 10x20 to t sqrt(g/h) = 1 (under a minute)

Writes bench/results/recommended{,_quick}.{json,md}.
"""
import os
import tempfile

import numpy as np

from harness import arg_parser, md_table, run_isph, write_results

SEED_GMRES_S = 2082.2
RUNS = [("db100_ilu", "default: GMRES(30) + ILU(0), rtol 1e-6", []),
        ("db100_bcgs", "BiCGStab + ILU(0)", ["-ksp_type", "bcgs"]),
        ("db100_amg", "GMRES + BoomerAMG", ["-pc_type", "hypre", "-pc_hypre_type", "boomeramg"])]


def slowest_solve(h5path):
    """The run's longest pressure solve (from FILE.h5's /solver rows), or None without it."""
    if not os.path.exists(h5path):
        return None
    import h5py
    with h5py.File(h5path) as f:
        g = f["solver"]
        k = int(np.argmax(g["solve_time_s"][...]))
        return {"step": int(g["step"][k]), "time_s": float(g["time"][k]),
                "iterations": int(g["iterations"][k]), "solve_time_s": float(g["solve_time_s"][k]),
                "relative_residual": float(g["residual_norm"][k] / g["rhs_norm"][k])}


def row(name, what, cmd, s, out):
    """A run's row of the table from its summary ``s`` and output ``out``."""
    st, m = s["stage_times_s"], s["metrics"]
    return {"name": name, "what": what, "command": "isph-petsc run " + " ".join(cmd),
            "wall_time_s": s["wall_time_s"], "steps": s["steps"],
            "ksp_solve_s": st["ksp_solve"], "setup_s": st["petsc_assembly"],
            "pressure_rows_s": st["pressure_rows"],
            "iterations_mean": s["solver"]["iterations_mean"],
            "iterations_max": s["solver"]["iterations_max"],
            "fallbacks": s["solver"]["direct_fallbacks"],
            "lost": s.get("time_stepping", {}).get("lost_particles", 0),
            "impact_time_diff": m.get("impact_time_diff"),
            "plateau_diff_rel": m.get("plateau_diff_rel"), "slowest_solve": slowest_solve(out)}


def table(rows, quick):
    """The comparison's markdown: a row per solver against the default and the seed, then each
    run's longest solve."""
    base = rows[0]["wall_time_s"]
    cells = []
    for r in rows:
        imp = r["impact_time_diff"]
        pl = r["plateau_diff_rel"]
        cells.append([r["what"], f"`{r['command']}`", f"{r['wall_time_s']:.0f}",
                      f"{r['wall_time_s'] / base:.2f}",
                      f"{SEED_GMRES_S / r['wall_time_s']:.1f}x faster", f"{r['ksp_solve_s']:.0f}",
                      f"{r['setup_s']:.0f}", f"{r['pressure_rows_s']:.0f}",
                      f"{r['iterations_mean']:.1f} / {r['iterations_max']}", r["fallbacks"],
                      r["lost"], "-" if imp is None else f"{imp:+.3f}",
                      "-" if pl is None else f"{100 * pl:+.1f} %"])
    L = ["# Recommended default on dam break b" + (" (quick)" if quick else ", 100x200 to t sqrt(g/h) = 8"),
         "", "Regenerate with `python bench/recommended.py" + (" --quick" if quick else "") + "`; "
         "one run at a time, one rank. Seed (serial Xeon E5-2665): GMRES 2082.2 s.", "",
         md_table(["solver", "command", "wall [s]", "vs default", "vs seed GMRES", "KSP [s]",
                   "set-up [s]", "rows [s]", "its mean / max", "LU fallbacks", "lost",
                   "impact dt*", "plateau"], cells), ""]
    for r in rows:
        w = r["slowest_solve"]
        if w:
            L.append(f"- {r['what']}: longest solve at step {w['step']} (t = {w['time_s']:.4g} s), "
                     f"{w['iterations']} iterations, {w['solve_time_s']:.1f} s, KSP residual norm "
                     f"{w['relative_residual']:.2g} of ||b||.")
    return "\n".join(L) + "\n"


def main(argv=None):
    """The three runs one after the other (or read from --from-dir), then the table."""
    ap = arg_parser(__doc__)
    ap.add_argument("--from-dir", default=None)
    a = ap.parse_args(argv)
    case = ["dam_break", "--preset", "b", "--dx", "0.06" if a.quick else "0.006"]
    if a.quick:
        case += ["--t-end", "0.25"]
    rows = []
    with tempfile.TemporaryDirectory() as work:
        for name, what, opts in RUNS:
            cmd = case + opts
            run = run_isph(cmd, name, work, reuse_dir=a.from_dir)
            rows.append(row(name, what, cmd, run.summary, run.output))
            print(f"{what}: {run.summary['wall_time_s']:.1f} s", flush=True)
    write_results(a.out, "recommended_quick" if a.quick else "recommended", {"rows": rows},
                  table(rows, a.quick))


if __name__ == "__main__":
    main()
