"""Dam-break validation and resolution study (issue 3 acceptance figures).

Runs the two presets of the seed at the particle numbers of its Figs. 8-9 (40x80 ... 100x200)
through the command line, exactly as a user would, and writes

  bench/results/dam_break_study.json   every run's metrics, time-stepping and stage timings
  bench/results/dam_break_study.md     the tables quoted in docs/design_findings.md
  bench/results/dam_break_front.png    preset a: front Z(T) per resolution vs Martin & Moyce
  bench/results/dam_break_pressure.png preset b: p1 per resolution vs Buchner (2002)

Convergence is reported as differences between successive resolutions: for the front the max
|Z_N - Z_finest| over T < 3, for the probe the impact time and the plateau mean.

    python bench/dam_break_study.py                 # all runs, 2 at a time (about 12 minutes)
    python bench/dam_break_study.py --quick         # 40x80 and 60x120 only
    python bench/dam_break_study.py --jobs 1        # one run at a time (wall times undisturbed)
    python bench/dam_break_study.py --sweep         # preset b 40x80: time step and gamma sweep
                                                    # (dam_break_sweep.json/.md)
    python bench/dam_break_study.py --constant-courant --presets b
                                                    # dt* = 0.008 (40 dx/h): 40x80's Courant
                                                    # number at every resolution (files *_courant)
"""
import math
import os
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from harness import RESULTS, arg_parser, md_table, run_isph, stamp, write_json, write_md
from isph_petsc.cases.dam_break import DT_STAR

L_A, H_B, G = 0.05715, 0.6, 9.81


def run_case(preset, n, workdir, extra=()):
    """Preset ``preset`` at ``n`` particles across (a: the column width, b: its height), with
    the options ``extra``: the run's summary and probe history, or the last line of its error."""
    dx = (L_A if preset == "a" else H_B) / n
    args = ["dam_break", "--preset", preset, "--dx", repr(dx)]
    run = run_isph([*args, *extra], f"{preset}{n}", workdir, check=False)
    if run.returncode != 0:
        return {"preset": preset, "n": n, "error": run.stderr.strip().splitlines()[-1:]}
    import h5py
    with h5py.File(run.output) as f:
        hist = {k: f["probes"][k][...].tolist() for k in f["probes"]}
        steps = {k: f["steps"][k][...].tolist() for k in ("time", "e_kinetic", "e_potential")
                 if k in f["steps"]}
    command = " ".join(["-m", "isph_petsc", "run", *args, "--output", "F.h5", "--quiet", *extra])
    return {"preset": preset, "n": n, "dx": dx, "command": command, "summary": run.summary,
            "history": hist, "energy_history": steps}


def impact_energy_drop(r, before=2.3, after=3.5):
    """E(t* = before) - E(t* = after) from /steps over the run's energy scale (the releasable
    potential energy): > 0 where the impact on the right wall (t* 2.4-2.6) dissipates, as the
    issue asks at every resolution; NaN without the energy columns."""
    eh, scale = r.get("energy_history") or {}, r["summary"].get("energy", {}).get("scale")
    if "e_kinetic" not in eh or not scale:
        return float("nan")
    t = np.array(eh["time"]) / math.sqrt(H_B / G)
    e = np.array(eh["e_kinetic"]) + np.array(eh["e_potential"])
    return float((np.interp(before, t, e) - np.interp(after, t, e)) / scale)


def step_args(preset, n, args):
    """The run's time-step options: none (the case's default), or with --constant-courant
    --dt-star DT_STAR (40 dx / h): the case's default step (the seed's 0.008) at h/dx = 40,
    scaled with dx, h the column height."""
    if not args.constant_courant:
        return ()
    dx_over_h = (L_A / n / (2 * L_A)) if preset == "a" else 1.0 / n
    return ("--dt-star", repr(DT_STAR * 40 * dx_over_h))


def front_curve(r):
    """(T, Z): the front's history in the dimensionless units of Martin & Moyce."""
    t = np.array(r["history"]["time"])
    return t * math.sqrt(2 * G / L_A), np.array(r["history"]["front"]) / L_A


def write_figures(runs, tag=""):
    """The front (preset a) and wall-pressure (preset b) figures, per resolution, with the
    records."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from isph_petsc import refdata
    from isph_petsc.validation.dam_break import FRONT_SHIFT
    a = [r for r in runs if r["preset"] == "a" and "summary" in r]
    b = [r for r in runs if r["preset"] == "b" and "summary" in r]
    if a:
        fig, ax = plt.subplots(figsize=(6.5, 4))
        for r in a:
            T, Z = front_curve(r)
            ax.plot(T + FRONT_SHIFT, Z, lw=1, label=f"{r['n']}x{2 * r['n']}")
        d = refdata.load(refdata.MARTIN_MOYCE)
        if d is not None:
            ax.plot(d[1][:, 0], d[1][:, 1], "ko", mfc="none", label="Martin & Moyce (1952)")
        ax.set_xlim(0, 3.6)
        ax.set_ylim(0.8, 5)
        ax.set_xlabel(f"T = t sqrt(2g/l) (ISPH_R shifted by {FRONT_SHIFT} in T)")
        ax.set_ylabel("Z = front / l")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title("dam break (a): surge front")
        fig.tight_layout()
        stamp(fig)
        fig.savefig(os.path.join(RESULTS, f"dam_break_front{tag}.png"), dpi=130)
        plt.close(fig)
    if b:
        fig, ax = plt.subplots(figsize=(8, 4))
        for r in b:
            t = np.array(r["history"]["time"]) / math.sqrt(H_B / G)
            ax.plot(t, np.array(r["history"]["p1"]) / (1000 * G * H_B), lw=0.8,
                    label=f"{r['n']}x{2 * r['n']}")
        d = refdata.load(refdata.BUCHNER)
        if d is not None:
            ax.plot(d[1][:, 0], d[1][:, 1], "ko", ms=3, mfc="none", label="Buchner (2002)")
        ax.axvspan(3.5, 5.5, color="0.92", zorder=-1)
        ax.set_xlabel("t sqrt(g/h)")
        ax.set_ylabel("p1 / (rho g h)")
        ax.set_xlim(0, 8)
        ax.set_ylim(-0.5, 3)
        ax.legend(fontsize=8, ncol=2)
        ax.set_title("dam break (b): right-wall pressure at 0.1833 h")
        fig.tight_layout()
        stamp(fig)
        fig.savefig(os.path.join(RESULTS, f"dam_break_pressure{tag}.png"), dpi=130)
        plt.close(fig)


def tables(runs, constant_courant=False):
    """The study's markdown: preset a's front errors, preset b's pressure figures and stage
    times, and the failed runs."""
    step = ("dt sqrt(g/h) = 0.008 (40 dx/h), the seed's step at 40x80 and its Courant number "
            "at every resolution" if constant_courant else "the seed's dt sqrt(g/h) = 0.008")
    regen = "python bench/dam_break_study.py" + (" --constant-courant" if constant_courant else "")
    lines = ["# Dam-break study (issue 3)", "",
             "Command per row: `python -m isph_petsc run dam_break --preset P --dx DX"
             + (" --dt-star DT" if constant_courant else "") + "` (the case's defaults "
             f"otherwise; {step}; one run at a time unless --jobs). Energies are fractions of "
             "the releasable potential energy (the summary's energy scale): created max = the "
             "largest E - E0 + E_removed - W over the run, energy left = (E - E0) at the end, "
             "energy drop = E(t* 2.3) - E(t* 3.5) over the impact. Regenerate with "
             f"`{regen}`.", ""]
    a = sorted([r for r in runs if r["preset"] == "a" and "summary" in r], key=lambda r: r["n"])
    b = sorted([r for r in runs if r["preset"] == "b" and "summary" in r], key=lambda r: r["n"])
    if a:
        lines += ["## Preset a: surge front against Martin & Moyce (shift 0.15 in T)", "",
                  front_table(a), ""]
    if b:
        lines += ["## Preset b: right-wall pressure against Buchner (2002)", "",
                  pressure_table(b), ""]
        fin = b[-1]["summary"]
        st = fin["stage_times_s"]
        tot = sum(st.values())
        lines += [f"## Stage times, preset b at {b[-1]['n']}x{2 * b[-1]['n']} "
                  f"(wall {fin['wall_time_s']:.0f} s, {fin['steps'] - 1} steps)", "",
                  md_table(["stage", "s", "share"],
                           [[k, f"{v:.1f}", f"{100 * v / tot:.0f}%"]
                            for k, v in sorted(st.items(), key=lambda kv: -kv[1])]), ""]
    for r in runs:
        if "error" in r:
            lines.append(f"- FAILED: preset {r['preset']} {r['n']}: {r['error']}")
    return "\n".join(lines) + "\n"


def front_table(a):
    """Preset a per resolution (finest last): front errors and the difference to the finest."""
    Tf, Zf = front_curve(a[-1])
    rows = []
    for r in a:
        m = r["summary"]["metrics"]
        T, Z = front_curve(r)
        sel = Tf < 3.0
        dz = float(np.max(np.abs(np.interp(Tf[sel], T, Z) - Zf[sel])))
        errs = " / ".join(f"{100 * v:+.1f}%" for v in m["front_error_rel"].values())
        bys = m["front_error_max_rel_by_shift"]
        rows.append([f"{r['n']}x{2 * r['n']}", f"{r['dx']:.3g}",
                     f"{100 * m['front_error_max_rel']:.1f}%", errs,
                     f"{100 * bys['0.1']:.1f}% / {100 * bys['0.2']:.1f}%", f"{dz:.3f}",
                     f"{r['summary']['wall_time_s']:.0f}"])
    return md_table(["particles", "dx [m]", "max rel. error T<3",
                     "errors at T = 0.83 / 1.22 / 2.00 / 2.55", "max error with shift 0.1 / 0.2",
                     "max dZ to finest, T<3", "wall [s]"], rows)


def pressure_table(b):
    """Preset b per resolution: impact, plateau and noise of p1, volume, density, steps."""
    rows = []
    for r in b:
        m, ts = r["summary"]["metrics"], r["summary"]["time_stepping"]
        en = r["summary"].get("energy", {})
        rows.append([f"{r['n']}x{2 * r['n']}",
                     f"{m['p1_impact_t_star']:.3f} ({m['impact_time_diff']:+.3f})",
                     f"{m['p1_plateau_mean']:.3f} ({100 * m['plateau_diff_rel']:+.1f}%)",
                     f"{plateau_std(r):.3f}",
                     _pct(en.get("created_max_rel")), _num(en.get("change_end_rel")),
                     f"{impact_energy_drop(r):.3f}", f"{ts['u_max']:.1f}",
                     f"{ts['courant_max']:.2f}" if "courant_max" in ts else "n/a",
                     f"{m['volume_change_rel']:+.2e}",
                     f"{ts['density_error_rms_mean']:.3f} / {ts['density_error_rms_max']:.3f}",
                     ts["lost_particles"], r["summary"]["steps"] - 1,
                     f"{r['summary']['wall_time_s']:.0f}"])
    record = b[0]["summary"]["metrics"].get("record_plateau_mean", float("nan"))
    return md_table(["particles", "impact t* (record 2.512)",
                     f"plateau mean 3.5-5.5 (record {record:.3f})", "p1 std in plateau",
                     "created max (of releasable)", "energy left at t* 8",
                     "energy drop t* 2.3-3.5", "u_max [m/s]", "Courant max (dt u_max/dx)",
                     "volume change", "density error rms (mean / max over steps)",
                     "lost particles", "steps", "wall [s]"], rows)


def _pct(v):
    """A fraction as a percentage, or n/a."""
    return "n/a" if v is None else f"{100 * v:.2f}%"


def _num(v):
    """A fraction to three places, or n/a."""
    return "n/a" if v is None else f"{v:+.3f}"


SWEEP = [("seed dt* 0.008 (default)", ()), ("--courant 0.25", ("--courant", "0.25")),
         ("--courant 0.5", ("--courant", "0.5")), ("--courant 1.0", ("--courant", "1.0")),
         ("--gamma 0", ("--gamma", "0")), ("--gamma 0.05", ("--gamma", "0.05")),
         ("--gamma 0.1", ("--gamma", "0.1")), ("--shifting 0", ("--shifting", "0")),
         ("--centre mls", ("--centre", "mls")), ("--free-slip false", ("--free-slip", "false")),
         ("--clamp-negative-pressure true", ("--clamp-negative-pressure", "true"))]


def plateau_std(r):
    """Standard deviation of p1/(rho g h) over t sqrt(g/h) in [3.5, 5.5]: the pressure noise."""
    t = np.array(r["history"]["time"]) / math.sqrt(H_B / G)
    p = np.array(r["history"]["p1"]) / (1000 * G * H_B)
    w = (t >= 3.5) & (t <= 5.5)
    return float(p[w].std()) if w.any() else float("nan")


def sweep(jobs):
    """Preset b at 40x80 once per SWEEP option: dam_break_sweep.{json,md}."""
    with tempfile.TemporaryDirectory() as tmp:
        def one(item):
            """One option's run, in its own folder (the runs go in parallel)."""
            label, extra = item
            sub = os.path.join(tmp, str(abs(hash(label))))
            os.makedirs(sub)
            return label, run_case("b", 40, sub, extra)
        with ThreadPoolExecutor(jobs) as ex:
            res = list(ex.map(one, SWEEP))
    md = sweep_table(res)
    print(md)
    write_md(os.path.join(RESULTS, "dam_break_sweep.md"), md)
    write_json(os.path.join(RESULTS, "dam_break_sweep.json"),
               {"runs": [{"option": lab, **{k: v for k, v in r.items()
                                                     if k not in ("history", "energy_history")}}
                         for lab, r in res]})
    return 0


def sweep_table(res):
    """The sweep's markdown from its (option, run) pairs."""
    rows = []
    for label, r in res:
        if "error" in r:
            rows.append([label, f"failed: {' '.join(r['error'])[:120]}"] + [None] * 8)
            continue
        m, ts = r["summary"]["metrics"], r["summary"]["time_stepping"]
        rows.append([label, f"{m['p1_impact_t_star']:.3f}",
                     f"{m.get('p1_plateau_mean', float('nan')):.3f}", f"{plateau_std(r):.3f}",
                     r["summary"]["steps"] - 1, f"{ts['u_max']:.1f}", ts["lost_particles"],
                     ts["wall_guard_moves"], f"{ts['density_error_rms_mean']:.3f}",
                     f"{r['summary']['wall_time_s']:.0f}"])
    lines = ["# Dam break (b), 40x80: time step, gamma, shifting and centre-term sweep", "",
             "`python -m isph_petsc run dam_break --preset b --dx 0.015 OPTION`; regenerate with "
             "`python bench/dam_break_study.py --sweep`.", "",
             md_table(["option", "impact t* (record 2.512)", "plateau mean (record 0.545)",
                       "p1 std in plateau", "steps", "u_max [m/s]", "lost particles",
                       "wall-guard moves", "density error rms (mean)", "wall [s]"], rows)]
    return "\n".join(lines) + "\n"


def main():
    """The resolution study (or, with --sweep, the option sweep)."""
    ap = arg_parser(__doc__, quick="40x80 and 60x120 only", out=False)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--presets", default="ab")
    ap.add_argument("--sweep", action="store_true", help="preset b 40x80 option sweep")
    ap.add_argument("--constant-courant", action="store_true",
                    help="the time step scaled with the spacing, dt sqrt(g/h) = 0.008 (40 dx/h), "
                         "so that every resolution runs at 40x80's Courant number (preset b; "
                         "preset a as its dx/h gives), instead of the seed's 0.008 at all")
    args = ap.parse_args()
    if args.sweep:
        os.makedirs(RESULTS, exist_ok=True)
        return sweep(args.jobs)
    ns = [40, 60] if args.quick else [40, 60, 80, 100]
    jobs = [(p, n) for p in args.presets for n in sorted(ns, reverse=True)]
    os.makedirs(RESULTS, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        with ThreadPoolExecutor(args.jobs) as ex:
            runs = list(ex.map(lambda j: run_case(j[0], j[1], tmp, step_args(j[0], j[1], args)),
                               jobs))
    tag = ("_quick" if args.quick else "") + ("_courant" if args.constant_courant else "")
    write_figures(runs, tag)
    md = tables(runs, args.constant_courant)
    print(md)
    slim = [{**{k: v for k, v in r.items() if k not in ("history", "energy_history")},
             **({"impact_energy_drop_rel": impact_energy_drop(r)}
                if r.get("preset") == "b" and "summary" in r else {})} for r in runs]
    write_json(os.path.join(RESULTS, f"dam_break_study{tag}.json"), {"runs": slim})
    write_md(os.path.join(RESULTS, f"dam_break_study{tag}.md"), md)
    return 1 if any("error" in r for r in runs) else 0


if __name__ == "__main__":
    sys.exit(main())
