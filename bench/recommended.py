"""The recommended default solver on the seed's largest dam break (issue 6 acceptance): dam
break (b) at 100x200 (dx = h/100, 20,000 fluid particles) to t sqrt(g/h) = 8, the default
GMRES(30) + ILU(0) at rtol 1e-6 against BiCGStab + ILU(0) and GMRES + BoomerAMG, one run at a
time, next to the seed's GMRES time (2082.2 s, serial Xeon E5-2665).

    python bench/recommended.py                  # three runs, about 15 min (nothing else running)
    python bench/recommended.py --from-dir DIR   # reuse DIR/NAME.summary.json where present
    python bench/recommended.py --quick          # 10x20 to t sqrt(g/h) = 1 (under a minute)

Writes bench/results/recommended{,_quick}.{json,md}.
"""
import argparse
import os
import tempfile

import numpy as np

from results_io import ROOT, run_isph, write_results

OUT = os.path.join(ROOT, "bench", "results")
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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--from-dir", default=None)
    ap.add_argument("--out", default=OUT)
    a = ap.parse_args(argv)
    case = ["dam_break", "--preset", "b", "--dx", "0.06" if a.quick else "0.006"]
    if a.quick:
        case += ["--t-end", "0.25"]
    rows = []
    with tempfile.TemporaryDirectory() as work:
        for name, what, opts in RUNS:
            cmd = case + opts
            _, err, s, out = run_isph(cmd, name, work, a.from_dir)
            if s is None:
                raise SystemExit(f"isph-petsc run {' '.join(cmd)} failed:\n{err[-2000:]}")
            slowest = slowest_solve(out)
            st, m = s["stage_times_s"], s["metrics"]
            rows.append({"name": name, "what": what, "command": "isph-petsc run " + " ".join(cmd),
                         "wall_time_s": s["wall_time_s"], "steps": s["steps"],
                         "ksp_solve_s": st["ksp_solve"], "setup_s": st["petsc_assembly"],
                         "pressure_rows_s": st["pressure_rows"],
                         "iterations_mean": s["solver"]["iterations_mean"],
                         "iterations_max": s["solver"]["iterations_max"],
                         "fallbacks": s["solver"]["direct_fallbacks"],
                         "lost": s.get("time_stepping", {}).get("lost_particles", 0),
                         "impact_time_diff": m.get("impact_time_diff"),
                         "plateau_diff_rel": m.get("plateau_diff_rel"), "slowest_solve": slowest})
            print(f"{what}: {s['wall_time_s']:.1f} s", flush=True)
    base = rows[0]["wall_time_s"]
    L = ["# Recommended default on dam break b" + (" (quick)" if a.quick else ", 100x200 to t sqrt(g/h) = 8"),
         "", "Regenerate with `python bench/recommended.py" + (" --quick" if a.quick else "") + "`; "
         "one run at a time, one rank. Seed (serial Xeon E5-2665): GMRES 2082.2 s.", "",
         "| solver | command | wall [s] | vs default | vs seed GMRES | KSP [s] | set-up [s] | "
         "rows [s] | its mean / max | LU fallbacks | lost | impact dt* | plateau |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        imp = r["impact_time_diff"]
        pl = r["plateau_diff_rel"]
        L.append(f"| {r['what']} | `{r['command']}` | {r['wall_time_s']:.0f} | "
                 f"{r['wall_time_s'] / base:.2f} | {SEED_GMRES_S / r['wall_time_s']:.1f}x faster | "
                 f"{r['ksp_solve_s']:.0f} | {r['setup_s']:.0f} | {r['pressure_rows_s']:.0f} | "
                 f"{r['iterations_mean']:.1f} / {r['iterations_max']} | {r['fallbacks']} | {r['lost']} | "
                 f"{'-' if imp is None else f'{imp:+.3f}'} | {'-' if pl is None else f'{100 * pl:+.1f} %'} |")
    L.append("")
    for r in rows:
        w = r["slowest_solve"]
        if w:
            L.append(f"- {r['what']}: longest solve at step {w['step']} (t = {w['time_s']:.4g} s), "
                     f"{w['iterations']} iterations, {w['solve_time_s']:.1f} s, KSP residual norm "
                     f"{w['relative_residual']:.2g} of ||b||.")
    write_results(a.out, "recommended_quick" if a.quick else "recommended", {"rows": rows},
                  "\n".join(L) + "\n")


if __name__ == "__main__":
    main()
