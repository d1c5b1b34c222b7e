"""Time per step against particle number (issue 6, item 4): the dam break (preset b) from
about 5,000 to 80,000 fluid particles (--dx h/50 ... h/200), a few fixed steps of the collapse
each, one rank; per stage the time per step, the fitted exponent t ~ N^k, the KSP iterations
per solve and the peak resident memory per particle, for the default GMRES + ILU(0) and for
GMRES + hypre BoomerAMG.

    python bench/size_scaling.py                 # 5k ... 80k, both solvers (~5 min)
    python bench/size_scaling.py --quick         # two small sizes (under a minute)

Writes bench/results/size_scaling.{json,md,png} (or *_quick with --quick).
"""
import os
import shutil
import sys
import tempfile

import numpy as np

from harness import arg_parser, md_table, run_isph, stamp, write_results

H = 0.6                                   # preset b's column height (l = 2h: N = 2 n^2)
SOLVERS = {"gmres+ilu (default)": (), "gmres+boomeramg": ("-pc_type", "hypre",
                                                          "-pc_hypre_type", "boomeramg")}
PER_STEP = ("viscosity", "predict", "neighbours", "density", "free_surface", "pressure_rows",
            "petsc_assembly", "ksp_solve", "correct", "wall_guard", "shift", "probes")


def run(n, t_end, petsc, work):
    """One run in its own process, with its peak RSS."""
    done = run_isph(["dam_break", "--dx", repr(H / n), "--t-end", repr(t_end), "--snapshot-every",
                     repr(t_end), "--checkpoint-interval", "0"], f"db{n}", work, petsc=petsc)
    s = done.summary
    steps = s["steps"]                    # pressure solves: the initial one + the time steps
    st = s["stage_times_s"]
    return {"n": n, "n_fluid": s["n_fluid"], "n_total": s["n_fluid"] + s["n_wall"] + s["n_dummy"],
            "solves": steps, "per_solve_s": {k: st.get(k, 0.0) / steps for k in PER_STEP},
            "iterations_mean": s["solver"]["iterations_mean"],
            "iterations_max": s["solver"]["iterations_max"], "wall_time_s": s["wall_time_s"],
            "peak_rss_mb": done.peak_rss_mb}


def exponent(ns, ts):
    """Least-squares slope of log t against log N (NaN with fewer than two positive points)."""
    ns, ts = np.asarray(ns, float), np.asarray(ts, float)
    ok = ts > 0
    return float(np.polyfit(np.log(ns[ok]), np.log(ts[ok]), 1)[0]) if ok.sum() >= 2 else float("nan")


def table(res):
    """The markdown: per solver, a row per size, then per stage the time against N and its
    exponent."""
    L = ["# Time per step against particle number (dam break b, one rank)", "",
         "Regenerate with `python bench/size_scaling.py`. Seconds per pressure solve (the "
         "initial one and each step of the first 0.04 s of the collapse, 21 solves; the first "
         "call of each kernel, numba loading its cache, is included) on this machine, nothing "
         "else running; exponent k of t ~ N^k fitted over all sizes; peak RSS of the run's "
         "process.", ""]
    for name, runs in res.items():
        N = [r["n_fluid"] for r in runs]
        L += [f"## {name}", "",
              md_table(["fluid N", "KSP iterations mean / max", "wall [s]", "per solve [s]",
                        "peak RSS [MB]", "RSS per particle [kB]"],
                       [[r["n_fluid"], f"{r['iterations_mean']:.1f} / {r['iterations_max']}",
                         f"{r['wall_time_s']:.1f}", f"{sum(r['per_solve_s'].values()):.3f}",
                         f"{r['peak_rss_mb']:.0f}", f"{1024 * r['peak_rss_mb'] / r['n_total']:.1f}"]
                        for r in runs]),
              "", stage_table(runs)]
        its = [r["iterations_mean"] for r in runs]
        a, b = runs[0], runs[-1]
        marginal = 1024 * (b["peak_rss_mb"] - a["peak_rss_mb"]) / (b["n_total"] - a["n_total"])
        L += ["", f"KSP iterations per solve grow as N^{exponent(N, its):.2f}. Memory: "
              f"{marginal:.1f} kB per added particle (walls and dummies counted) on top of "
              f"about {a['peak_rss_mb'] - a['n_total'] * marginal / 1024:.0f} MB for the "
              "interpreter, numba and PETSc.", ""]
    return "\n".join(L)


def stage_table(runs):
    """Per stage (and in total) the time per solve at each size and the fitted exponent."""
    N = [r["n_fluid"] for r in runs]
    rows = []
    keys = sorted(PER_STEP, key=lambda k: -runs[-1]["per_solve_s"][k])
    for k in keys + ["total"]:
        ts = [sum(r["per_solve_s"].values()) if k == "total" else r["per_solve_s"][k]
              for r in runs]
        if max(ts) <= 0:
            continue
        rows.append([k, *(f"{t * 1e3:.1f} ms" for t in ts), f"{exponent(N, ts):.2f}"])
    return md_table(["stage", *N, "exponent k"], rows)


def figure(res, path):
    """Time per solve per stage against N, log-log, a panel per solver, to ``path``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(res), figsize=(6 * len(res), 4.5), squeeze=False, sharey=True)
    for ax, (name, runs) in zip(axes[0], res.items()):
        N = [r["n_fluid"] for r in runs]
        for k in ("ksp_solve", "pressure_rows", "petsc_assembly", "neighbours", "shift"):
            ax.loglog(N, [r["per_solve_s"][k] for r in runs], "o-", label=k)
        ax.loglog(N, [sum(r["per_solve_s"].values()) for r in runs], "k-", lw=2, label="total")
        ref = np.array([N[0], N[-1]], float)
        t0 = sum(runs[0]["per_solve_s"].values())
        ax.loglog(ref, t0 * ref / ref[0], "k:", lw=1, label="linear in N")
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("fluid particles N")
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].set_ylabel("seconds per pressure solve")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    stamp(fig)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    """Every size with both solvers, then size_scaling{,_quick}.{json,md,png}."""
    a = arg_parser(__doc__).parse_args(argv)
    sizes, t_end = ([20, 28], 0.01) if a.quick else ([50, 71, 100, 141, 200], 0.04)
    work = tempfile.mkdtemp(prefix="isph_size_")
    res = {}
    try:
        for name, petsc in SOLVERS.items():
            res[name] = []
            for n in sizes:
                res[name].append(run(n, t_end, petsc, work))
                r = res[name][-1]
                print(f"{name}, {r['n_fluid']} fluid: {sum(r['per_solve_s'].values()):.3f} s per "
                      f"solve, {r['iterations_mean']:.1f} iterations, {r['peak_rss_mb']:.0f} MB",
                      flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    stem = "size_scaling_quick" if a.quick else "size_scaling"
    write_results(a.out, stem, res, table(res))
    figure(res, os.path.join(a.out, stem + ".png"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
