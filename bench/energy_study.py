"""The energy budget of dam break b against the time step, one candidate cause at a time
(issue 17, item 2): every step's budget from /steps (isph_petsc.energy), not the snapshots.

For each variant (the defaults, and the defaults with one option changed: the density term off,
at the project-wide 0.01 or acting as a displacement, shifting off, the pairwise-symmetric
pressure gradient, the Rankine radius R_i at 0.75 or 1 of the mean neighbour distance instead
of 0.5, both within the range the method note gives, and R_i at 1 together with the density
term off or acting as a displacement; the wall guard's share is read off the budget) and
each fixed step dt* = dt sqrt(g/h) of the sweep, one run of preset b to t sqrt(g/h) = 8 gives

  created_max   the largest E - E0 + E_removed - W over the run (what the scheme created),
  left_end      E - E0 at the end (negative: dissipated),
  and the run totals of the pressure's work, the density displacement's, the shift's, the wall
  guard's and the viscous work, each as a fraction of the releasable potential energy
  rho g A (h - A/w) / 2, and the Buchner impact time and plateau against the record;

the criterion of issue 17 is created_max <= 0.005 at every step, and left_end within 0.05
across the time steps. A variant that changes a default is a measurement here, not a new
default: a default changes only with every case rerun.

    python bench/energy_study.py            # 40x80, dt* 0.004-0.064, all variants (~60 min)
    python bench/energy_study.py --variants 'r_factor 0.75' 'r_factor 1'   # those two only
    python bench/energy_study.py --adaptive # the adaptive step, C 0.25-2, instead of fixed dt*
    python bench/energy_study.py --quick    # 10x20, dt* 0.008 and 0.032, two variants (~1 min)
    python bench/energy_study.py --n 100 --dt-stars 0.008 --variants defaults   # one step
    python bench/energy_study.py --n 20     # another resolution (n particles over the height,
                                            # 2n across the column: here 20x40)

Writes bench/results/energy_study{,_quick}.{json,md} (with --variants:
energy_study_<variants>.{json,md}, e.g. energy_study_r_factor075_r_factor1).
"""
import os
import tempfile
from concurrent.futures import ThreadPoolExecutor

from harness import arg_parser, md_table, run_isph, write_results

H = 0.6
VARIANTS = {"defaults": [], "gamma 0": ["--gamma", "0"], "gamma 0.01": ["--gamma", "0.01"],
            "shifting 0": ["--shifting", "0"], "gradient symmetric": ["--gradient", "symmetric"],
            "density position": ["--density-term", "position"],
            "r_factor 0.75": ["--r-factor", "0.75"], "r_factor 1": ["--r-factor", "1.0"],
            "r_factor 1 + gamma 0": ["--r-factor", "1.0", "--gamma", "0"],
            "r_factor 1 + density position": ["--r-factor", "1.0", "--density-term", "position"],
            "surface linear": ["--surface-mls", "linear"],
            "surface linear + density position": ["--surface-mls", "linear", "--density-term",
                                                  "position"],
            "surface linear + r_factor 1": ["--surface-mls", "linear", "--r-factor", "1.0"],
            "surface linear + gamma 0": ["--surface-mls", "linear", "--gamma", "0"],
            "surface linear + r_factor 1 + gamma 0": ["--surface-mls", "linear", "--r-factor",
                                                      "1.0", "--gamma", "0"],
            "continuity": ["--density-estimator", "continuity"],
            "surface linear + continuity": ["--surface-mls", "linear", "--density-estimator",
                                            "continuity"],
            "surface linear + continuity + density position": [
                "--surface-mls", "linear", "--density-estimator", "continuity", "--density-term",
                "position"],
            "surface linear + continuity-rankine": ["--surface-mls", "linear",
                                                    "--density-estimator", "continuity-rankine"],
            "surface linear + r_factor 1 + continuity": ["--surface-mls", "linear", "--r-factor",
                                                         "1.0", "--density-estimator",
                                                         "continuity"],
            "unbiased carry": ["--shift-carry", "unbiased"],
            "surface linear + continuity + unbiased carry": [
                "--surface-mls", "linear", "--density-estimator", "continuity", "--shift-carry",
                "unbiased"],
            "row bias corrected": ["--row-bias", "corrected"],
            # the rows as interpolated: the default, except at 6174f23-bdcd8bc (variants that
            # do not name a row bias meant these rows, except in results made there)
            "row bias raw": ["--row-bias", "raw"],
            "surface linear + row bias raw": ["--surface-mls", "linear", "--row-bias", "raw"],
            "surface linear + row bias corrected": ["--surface-mls", "linear", "--row-bias",
                                                    "corrected"],
            "surface linear + continuity + unbiased carry + row bias corrected": [
                "--surface-mls", "linear", "--density-estimator", "continuity", "--shift-carry",
                "unbiased", "--row-bias", "corrected"],
            # with the corrected rows: the default at 6174f23-bdcd8bc, where their results
            # were made
            "sheet rows blended": ["--sheet-rows", "blended", "--row-bias", "corrected"],
            "surface linear + continuity + unbiased carry + sheet rows blended": [
                "--surface-mls", "linear", "--density-estimator", "continuity", "--shift-carry",
                "unbiased", "--sheet-rows", "blended", "--row-bias", "corrected"],
            # the shift's surface correction along the free-surface neighbours' normals
            "shift normal surface": ["--shift-normal", "surface"],
            "row bias corrected + shift normal surface": ["--row-bias", "corrected",
                                                          "--shift-normal", "surface"],
            "shift normal faded": ["--shift-normal", "faded"],
            "shift normal held": ["--shift-normal", "held"],
            "row bias corrected + shift normal held": ["--row-bias", "corrected",
                                                       "--shift-normal", "held"],
            "shift normal surface+faded": ["--shift-normal", "surface+faded"],
            "row bias corrected + shift normal surface+faded": ["--row-bias", "corrected",
                                                                "--shift-normal",
                                                                "surface+faded"],
            "row bias corrected + shift normal faded": ["--row-bias", "corrected",
                                                        "--shift-normal", "faded"],
            "free slip off": ["--free-slip", "false"],
            "surface linear + free slip off": ["--surface-mls", "linear", "--free-slip", "false"],
            # Since f5b4f9f the defaults are the linear corrected rows near the surface, the
            # carried density, the unbiased update and the held normal, so the variants above
            # that name those options repeat the defaults there; a results file made before
            # f5b4f9f is relative to the old defaults (each names its commit). The new
            # defaults with one of their parts taken back, and the old defaults whole:
            "surface same": ["--surface-mls", "same"],
            "summation": ["--density-estimator", "summation"],
            "taylor carry": ["--shift-carry", "taylor"],
            "shift normal support": ["--shift-normal", "support"],
            "old defaults": ["--surface-mls", "same", "--row-bias", "raw", "--density-estimator",
                             "summation", "--shift-carry", "taylor", "--shift-normal",
                             "support"]}
TERMS = ("de_pressure", "de_density", "de_shift", "de_wall_guard", "de_viscosity")


def one(variant, step, n, workdir, adaptive=False):
    """One run at the fixed step dt* = step, or (adaptive) at the Courant number C = step: its
    budget figures, or its error."""
    name = f"{variant.replace(' ', '_')}_{'C' if adaptive else ''}{step}"
    stepping = ["--courant", str(step)] if adaptive else ["--dt-star", str(step)]
    run = run_isph(["dam_break", "--preset", "b", "--dx", repr(H / n), *stepping,
                    *VARIANTS[variant]], name, workdir, check=False)
    row = {"variant": variant, "n": n,
           **({"courant": step} if adaptive else {"dt_star": step})}
    if run.returncode != 0:
        return {**row, "error": (run.stderr.strip().splitlines() or ["?"])[-1]}
    e = run.summary["energy"]
    return {**row, "created_max": e["created_max_rel"], "created_max_t_star":
            e["created_max_time"] / (H / 9.81) ** 0.5, "left_end": e["change_end_rel"],
            **{t: e["stage_totals_rel"][t] for t in TERMS},
            "pressure_gain_steps": e["pressure_gain_steps"], "steps": run.summary["steps"],
            "dt_star_mean": run.summary["time_stepping"]["dt_mean"] * (9.81 / H) ** 0.5,
            "density_error_rms_mean": run.summary["time_stepping"]["density_error_rms_mean"],
            "continuity_error_rms_mean": run.summary["time_stepping"].get(
                "continuity_error_rms_mean"),
            "impact_time_diff": run.summary["metrics"].get("impact_time_diff"),
            "plateau_diff_rel": run.summary["metrics"].get("plateau_diff_rel"),
            "u_max": run.summary["time_stepping"]["u_max"],
            "lost": run.summary["time_stepping"]["lost_particles"],
            "wall_time_s": run.summary["wall_time_s"]}


def step_label(r):
    """The run's step: dt*, or for the adaptive step its mean dt* (if it ran) and C."""
    if "courant" not in r:
        return r["dt_star"]
    return f"{r['dt_star_mean']:.4f} (C {r['courant']})" if "dt_star_mean" in r else \
        f"- (C {r['courant']})"


def table(rows):
    """A markdown row per run."""
    def f(r, k, fmt="{:+.4f}"):
        return fmt.format(r[k]) if r.get(k) is not None else "-"   # None: not measured
    return md_table(["variant", "dt* (C)", "created max", "at t*", "left at t* = 8",
                     "pressure work", "density move", "shift", "wall guard", "viscous", "rho* rms",
                     "impact dt*", "plateau", "note"],
                    [[r["variant"], step_label(r), f(r, "created_max"),
                      f(r, "created_max_t_star", "{:.2f}"), f(r, "left_end"),
                      *(f(r, t) for t in TERMS), f(r, "density_error_rms_mean", "{:.3f}"),
                      f(r, "impact_time_diff", "{:+.3f}"), f(r, "plateau_diff_rel", "{:+.3f}"),
                      note(r)] for r in rows])


def note(r):
    """The run's error, or the fluid particles it lost (the table's figures hold for what was
    left)."""
    if "error" in r:
        return r["error"]
    return f"{r['lost']} lost, u_max {r['u_max']:.1f} m/s" if r.get("lost") else ""


def main():
    ap = arg_parser(__doc__, quick="10x20, two time steps, two variants")
    ap.add_argument("--n", type=int, default=None,
                    help="particles over the column height (default 40: 40x80)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--adaptive", action="store_true",
                    help="sweep the adaptive step's Courant number C over 0.25-2 (issue 17's "
                         "range) instead of the fixed dt*; results to energy_study_adaptive*")
    ap.add_argument("--dt-stars", type=float, nargs="+", default=None, metavar="DT_STAR",
                    help="run only these fixed steps (or Courant numbers with --adaptive); the "
                         "results stem then names them")
    ap.add_argument("--variants", nargs="+", choices=tuple(VARIANTS), metavar="VARIANT",
                    help="run only these variants (quoted names, e.g. 'r_factor 1'); the "
                         "results then go to energy_study_<variants>.json/.md")
    a = ap.parse_args()
    n = a.n or (10 if a.quick else 40)
    if a.adaptive:
        steps = (0.5, 2.0) if a.quick else (0.25, 0.5, 1.0, 2.0)
    else:
        steps = (0.008, 0.032) if a.quick else (0.004, 0.008, 0.016, 0.032, 0.064)
    chosen = None if a.quick else a.dt_stars      # --quick keeps its own steps
    if chosen:
        steps = tuple(chosen)
    variants = (("defaults", "gamma 0") if a.quick else
                tuple(a.variants) if a.variants else tuple(VARIANTS))
    jobs = [(v, s) for v in variants for s in steps]
    with tempfile.TemporaryDirectory() as workdir, ThreadPoolExecutor(a.jobs) as pool:
        rows = list(pool.map(lambda job: one(*job, n, workdir, a.adaptive), jobs))
    spread = {}
    for v in variants:
        left = [r["left_end"] for r in rows if r["variant"] == v and "left_end" in r]
        spread[v] = max(left) - min(left) if len(left) > 1 else None   # one step: no spread
    md = (f"Dam break b at {n}x{2 * n} to t* = 8 (fractions of the releasable energy; "
          "criterion: created max <= 0.005, left spread <= 0.05"
          + ("; adaptive step, dt* is the run's mean" if a.adaptive else "") + ")\n\n"
          + table(rows) + "\n\n"
          + md_table(["variant", "spread of 'left' over " + ("C" if a.adaptive else "dt*")],
                     [[v, "-" if s is None else f"{s:.3f}"] for v, s in spread.items()]))
    parts = (["energy_study"] + (["adaptive"] if a.adaptive else [])
             + (["quick"] if a.quick else [f"{n}x{2 * n}"] if a.n and a.n != 40 else [])
             + ([v.replace(" + ", "_").replace(" ", "").replace(".", "") for v in a.variants]
                if a.variants and not a.quick else [])
             + ([("C" if a.adaptive else "dt")
                 + "_".join(f"{x:g}".replace(".", "") for x in steps)]
                if chosen else []))
    stem = "_".join(parts)
    write_results(a.out, stem, {"rows": rows, "spread": spread, "n": n, "adaptive": a.adaptive},
                  md)


if __name__ == "__main__":
    main()
