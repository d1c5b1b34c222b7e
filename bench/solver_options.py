"""Solver options beyond the seed (issue 6, item 3): warm start from the previous step's
pressure, preconditioner reuse across steps, GMRES restart length, right preconditioning and
BoomerAMG, on the dam break (preset b) through the first impact (t sqrt(g/h) = 3), each against
the default GMRES(30) + ILU(0), warm-started, left-preconditioned, PC rebuilt every step.

Equal error: every variant solves to the same rtol 1e-6; its error is measured against a
reference run at rtol 1e-10 (same everything else) as the rms difference of the right-wall
pressure p1 over the run (in rho g h) and the largest difference of the surge front (in h).

    python bench/solver_options.py            # 40x80 (~3 min)
    python bench/solver_options.py --quick    # 10x20, t sqrt(g/h) = 1 (under a minute)

Writes bench/results/solver_options{,_quick}.{json,md}.
"""
import shutil
import sys
import tempfile

import h5py
import numpy as np

from harness import arg_parser, md_table, run_isph, write_results

H, G = 0.6, 9.81
VARIANTS = [
    ("default (warm start, PC every step, GMRES(30), left)", ()),
    ("cold start", ("-isph_cold_start",)),
    ("PC reused for 5 solves", ("-isph_reuse_pc", "5")),
    ("PC reused for 20 solves", ("-isph_reuse_pc", "20")),
    ("GMRES(60)", ("-ksp_gmres_restart", "60")),
    ("right preconditioning", ("-ksp_pc_side", "right")),
    ("BoomerAMG", ("-pc_type", "hypre", "-pc_hypre_type", "boomeramg")),
    ("BoomerAMG, PC reused for 5", ("-pc_type", "hypre", "-pc_hypre_type", "boomeramg",
                                    "-isph_reuse_pc", "5")),
]


def run(dx, t_end, petsc, work, tag):
    """The dam break with PETSc options ``petsc``: (its row, its probe histories)."""
    done = run_isph(["dam_break", "--dx", repr(dx), "--t-end", repr(t_end),
                     "--checkpoint-interval", "0", "--snapshot-every", repr(t_end)], tag, work,
                    petsc=petsc)
    s = done.summary
    with h5py.File(done.output) as f:
        hist = {k: f["probes"][k][...] for k in ("time", "p1", "front")}
    st = s["stage_times_s"]
    return {"petsc": " ".join(petsc), "iterations_mean": s["solver"]["iterations_mean"],
            "ksp_solve_s": st["ksp_solve"], "setup_s": st["petsc_assembly"],
            "solver_s": st["ksp_solve"] + st["petsc_assembly"], "wall_time_s": s["wall_time_s"],
            "fallbacks": s["solver"]["direct_fallbacks"], "steps": s["steps"]}, hist


SMOOTH_T_STAR = 2.0     # before the surge reaches the far wall (t sqrt(g/h) ~ 2.5): smooth flow


def errors(hist, ref):
    """Against the reference (same fixed time step, so the samples coincide): the largest
    front difference [h] while the flow is smooth (t sqrt(g/h) <= SMOOTH_T_STAR), where it
    measures the solver's accuracy, and the p1 rms difference [rho g h] over the whole run,
    which after the impact mostly measures the flow's own sensitivity (any two runs that
    differ by round-off part there)."""
    n = min(len(hist["time"]), len(ref["time"]))
    smooth = ref["time"][:n] <= SMOOTH_T_STAR * np.sqrt(H / G)
    dp = (hist["p1"][:n] - ref["p1"][:n]) / (1000.0 * G * H)
    df = np.abs(hist["front"][:n] - ref["front"][:n])[smooth] / H
    return {"p1_rms_diff": float(np.sqrt(np.mean(dp ** 2))),
            "front_max_diff": float(df.max()) if df.size else float("nan")}


def table(rows, dx, t_end):
    """The markdown: a row per variant against the default."""
    base = rows[0]
    L = ["# Solver options beyond the seed (dam break b)", "",
         f"Regenerate with `python bench/solver_options.py`. dx = {dx:g} m, to t = {t_end:.3f} s "
         f"({base['steps']} pressure solves), one rank, rtol 1e-6; the solver time is "
         "ksp_solve + petsc_assembly (the matrix and the preconditioner's set-up); errors "
         "against the same run at rtol 1e-10.", "",
         md_table(["variant", "PETSc options", "iterations per solve", "solver [s]", "speed-up",
                   f"front max diff, t sqrt(g/h) <= {SMOOTH_T_STAR:g} [h]",
                   "p1 rms diff, whole run (impact: chaotic) [rho g h]", "direct fallbacks"],
                  [[r["name"], f"`{r['petsc'] or '(none)'}`", f"{r['iterations_mean']:.1f}",
                    f"{r['solver_s']:.2f}", f"{base['solver_s'] / r['solver_s']:.2f}",
                    f"{r['front_max_diff']:.2e}", f"{r['p1_rms_diff']:.2e}", r["fallbacks"]]
                   for r in rows])]
    return "\n".join(L) + "\n"


def main(argv=None):
    """The reference and every variant, then solver_options{,_quick}.{json,md}."""
    a = arg_parser(__doc__).parse_args(argv)
    dx, ts = (H / 10, 1.0) if a.quick else (H / 40, 3.0)
    t_end = ts * np.sqrt(H / G)
    work = tempfile.mkdtemp(prefix="isph_opts_")
    rows = []
    try:
        _, ref = run(dx, t_end, ("-ksp_rtol", "1e-10"), work, "ref")
        for k, (name, petsc) in enumerate(VARIANTS):
            r, hist = run(dx, t_end, petsc, work, f"v{k}")
            r.update(name=name, **errors(hist, ref))
            rows.append(r)
            print(f"{name}: {r['iterations_mean']:.1f} iterations, solver {r['solver_s']:.2f} s",
                  flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    write_results(a.out, "solver_options_quick" if a.quick else "solver_options",
                  {"dx": dx, "t_end": t_end, "rows": rows}, table(rows, dx, t_end))
    return 0


if __name__ == "__main__":
    sys.exit(main())
