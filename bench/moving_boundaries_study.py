"""Moving-boundary validation (issue 4 acceptance figures): sloshing (seed and Faltinsen) and
solitary waves (seed and Grilli), run through the command line as a user would.

Writes bench/results/moving_boundaries.json (every run's summary: metrics, time stepping, stage
timings, wall time) and bench/results/moving_boundaries.md (the tables quoted in docs/design_findings.md),
and, per run, the case's own figures (``isph-petsc plot``) under bench/results/figures/ for the
runs marked as published.

    python bench/moving_boundaries_study.py                   # everything (hours on 2 cores)
    python bench/moving_boundaries_study.py --only solitary grilli --jobs 2
    python bench/moving_boundaries_study.py --quick           # short runs: a smoke check (~2 min)

Groups (--only):
  sloshing   seed case, --ny 20 30 40 50 (the seed's 20x100 ... 50x250), inertial frame, and
             --ny 20 in the tank frame: frame agreement and resolution convergence of p1
  faltinsen  Faltinsen et al. (2000) preset at ny 26 and 40: elevation against the record and
             against linear potential theory
  solitary   seed case, --ny 18 25 31 37 (fluid particles 8,704 ... 36,829 against the seed's
             9,185 ... 36,760): generated amplitude and sech^2 fit before the slope, p1
  grilli     Grilli et al. (1994) shoaling at --ny 20: peak elevations at the gauges
"""
import json
import os
import shutil
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor, as_completed

import numpy as np

from harness import ROOT, arg_parser, plot, run_isph, write_json, write_md

# (case, arguments, publish its figures, rough single-core minutes on this machine); the runs
# are started longest first so that --jobs 2 keeps both cores busy to the end
GROUPS = {
    "sloshing": [("sloshing", ["--ny", str(n)], n == 20, m) for n, m in ((20, 5), (30, 10), (40, 20), (50, 35))]
    + [("sloshing", ["--ny", "20", "--frame", "tank"], True, 5)],
    "faltinsen": [("sloshing", ["--preset", "faltinsen"], True, 5),
                  ("sloshing", ["--preset", "faltinsen", "--ny", "40"], True, 12)],
    "solitary": [("solitary_wave", ["--ny", str(n)], n == 18, m) for n, m in ((18, 8), (25, 17), (31, 30), (37, 45))],
    "grilli": [("solitary_wave", ["--preset", "grilli", "--ny", "20"], True, 25)],
}
QUICK = {
    "sloshing": [("sloshing", ["--ny", "10", "--t-end", "0.5"], False, 0.3),
                 ("sloshing", ["--ny", "10", "--t-end", "0.5", "--frame", "tank"], False, 0.3)],
    "faltinsen": [("sloshing", ["--preset", "faltinsen", "--ny", "10", "--t-end", "0.5"], False, 0.3)],
    "solitary": [("solitary_wave", ["--ny", "8", "--t-end", "0.8"], False, 0.3)],
    "grilli": [("solitary_wave", ["--preset", "grilli", "--ny", "6", "--t-end", "0.8"], False, 0.3)],
}


def label(case, args):
    """The run's name in the tables and for --skip: the case and its arguments."""
    return case + " " + " ".join(args)


def file_stem(case, args):
    """The run's output name (FILE.h5, FILE.summary.json), as --from-dir expects it."""
    return (case + "_" + "_".join(a.lstrip("-") for a in args)).replace(".", "p")


def read_probes(path):
    """Probe histories of an output file (kept in memory for the comparisons, not in the JSON)."""
    import h5py
    with h5py.File(path, "r") as f:
        return {k: f["probes"][k][...] for k in f["probes"]}


def run_one(job, workdir, figdir, existing=None):
    """One job: its record (command, exit code, elapsed time, summary, probe histories kept
    in memory as "_hist", error or published figures); ``existing``: --from-dir."""
    case, args, publish, _ = job
    name = file_stem(case, args)
    t0 = time.perf_counter()
    if existing and os.path.exists(os.path.join(existing, name + ".h5")):
        # --from-dir: the output of an earlier study with the same command, not run again
        out = os.path.join(existing, name + ".h5")
        rc, err = 0, ""
    else:
        run = run_isph([case, *args], name, workdir, check=False)
        out, rc, err = run.output, run.returncode, run.stderr
    rec = {"case": case, "args": args, "command": "isph-petsc run " + label(case, args),
           "returncode": rc, "elapsed_s": time.perf_counter() - t0}
    spath = os.path.splitext(out)[0] + ".summary.json"
    if os.path.exists(spath):
        rec["summary"] = json.load(open(spath))
    if os.path.exists(out):
        rec["_hist"] = read_probes(out)
    if rc != 0:
        rec["error"] = err.strip().splitlines()[-3:]
    elif publish and figdir:
        rec["figures"] = [os.path.relpath(os.path.join(figdir, os.path.basename(f)), ROOT)
                          for f in plot(out, figdir) or []]
    print(f"{label(case, args)}: rc {rc}, {rec['elapsed_s']:.0f} s", flush=True)
    return rec


def rounded(v, digits=4):
    """v with every float rounded (for readable tables)."""
    if isinstance(v, float):
        return round(v, digits)
    if isinstance(v, dict):
        return {k: rounded(x, digits) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [rounded(x, digits) for x in v]
    return v


def fmt(v, f="{:.3f}"):
    """``v`` formatted with ``f`` if a number, "-" if None."""
    return "-" if v is None else (f.format(v) if isinstance(v, (int, float)) else str(v))


def _series(r, name):
    """(time, probe ``name``) of a run record, None without it."""
    h = r.get("_hist")
    return None if h is None or name not in h else (np.asarray(h["time"]), np.asarray(h[name]))


def comparisons(runs):
    """Cross-run figures: sloshing frame agreement (inertial vs tank, same ny) and resolution
    convergence of p1 (rms difference of p1/(rho g d) between successive ny over 1.5-7 s, after
    start-up; the fixed dt gives the same sample times), and the solitary wave's gauge peaks
    per resolution."""
    out = {}
    rho_g_d = 1000.0 * 9.81 * 0.12
    slosh = {}
    for r in runs:
        if r["case"] == "sloshing" and "--preset" not in r["args"] and "_hist" in r:
            frame = "tank" if "tank" in r["args"] else "inertial"
            ny = int(r["args"][r["args"].index("--ny") + 1])
            slosh[(frame, ny)] = r

    from isph_petsc.validation.sloshing import SMOOTH_S, impact_periodicity, smoothed

    def diff(ra, rb, t0=1.5):
        """p1/(rho g d) smoothed over SMOOTH_S (the raw wet-phase signal is spiky), compared on
        a common grid over t >= t0."""
        ta, pa = _series(ra, "p1")
        tb, pb = _series(rb, "p1")
        sa, sb = smoothed(ta, pa / rho_g_d), smoothed(tb, pb / rho_g_d)
        grid = np.arange(t0, min(ta[-1], tb[-1]), 0.002)
        if grid.size < 10:
            return None
        da, db = np.interp(grid, ta, sa), np.interp(grid, tb, sb)
        return {"rms_diff": float(np.sqrt(np.mean((da - db) ** 2))),
                "rms_a": float(np.sqrt(np.mean(da ** 2))), "rms_b": float(np.sqrt(np.mean(db ** 2))),
                "mean_diff": float(np.mean(da - db)),
                "correlation": float(np.corrcoef(da, db)[0, 1]),
                "window_s": [t0, float(grid[-1])], "smoothing_s": SMOOTH_S}
    out["sloshing_impacts"] = {
        f"{f} ny{ny}": impact_periodicity(*_series(r, "p1")[:1], _series(r, "p1")[1] / rho_g_d, 1.5)
        for (f, ny), r in sorted(slosh.items())}
    if ("inertial", 20) in slosh and ("tank", 20) in slosh:
        out["sloshing_frames_ny20_p1_over_rho_g_d"] = diff(slosh[("inertial", 20)], slosh[("tank", 20)])
    nys = sorted(ny for f, ny in slosh if f == "inertial")
    for a, b in zip(nys, nys[1:]):
        out[f"sloshing_p1_ny{a}_vs_ny{b}"] = diff(slosh[("inertial", a)], slosh[("inertial", b)])
    sol = {}
    for r in runs:
        if r["case"] == "solitary_wave" and "--preset" not in r["args"] and "summary" in r:
            ny = int(r["args"][r["args"].index("--ny") + 1])
            g = r["summary"].get("metrics", {}).get("gauges", {})
            sol[str(ny)] = {k: round(v["eta_max_over_a"], 4) for k, v in g.items() if "fit_amplitude_over_a" in v}
    if sol:
        out["solitary_incident_peak_eta_over_a_by_ny"] = sol
    return out


def merged(old, new):
    """The cross-run figures of an earlier study (--merge) updated with the ones computable now:
    per-run entries of a figure's dict are replaced or added, whole figures replaced."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in old.items()}
    for k, v in new.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict) and k in (
                "sloshing_impacts", "solitary_incident_peak_eta_over_a_by_ny"):
            out[k].update(v)
        elif v is not None or k not in out:
            out[k] = v
    return out


def tables(runs, cmp):
    """The study's markdown: a section per run, then the comparisons between runs."""
    L = ["# Moving boundaries (issue 4)", "",
         "Regenerate with `python bench/moving_boundaries_study.py` (groups: --only sloshing "
         "faltinsen solitary grilli). Times are wall seconds on this 2-core machine, one core "
         "per run; stage times from the run summary.", ""]
    for r in runs:
        s = r.get("summary", {})
        m = s.get("metrics", {})
        ts = s.get("time_stepping", {})
        L += [f"## `{r['command']}`", "",
              f"- exit code {r['returncode']}, wall {fmt(s.get('wall_time_s'), '{:.0f}')} s, steps "
              f"{s.get('steps', '-')}, fluid particles {s.get('n_fluid', '-')}, lost "
              f"{ts.get('lost_particles', '-')}, density error rms mean/max "
              f"{fmt(ts.get('density_error_rms_mean'))}/{fmt(ts.get('density_error_rms_max'))}, "
              f"u_max over the run {fmt(ts.get('u_max'), '{:.2f}')} m/s"]
        if "error" in r:
            L.append(f"- error: {' '.join(r['error'])}")
        flat = {k: v for k, v in m.items() if not isinstance(v, (dict, list))}
        if flat:
            L.append("- metrics: " + ", ".join(f"{k} = {fmt(v, '{:.4g}')}" for k, v in flat.items()))
        for k, v in m.items():
            if isinstance(v, dict):
                L.append(f"- {k}: " + json.dumps(rounded(v))[:1500])
        st = s.get("stage_times_s", {})
        if st:
            tot = sum(st.values())
            L.append("- stages: " + ", ".join(f"{k} {v:.1f} s ({100 * v / tot:.0f}%)"
                                              for k, v in sorted(st.items(), key=lambda kv: -kv[1])))
        for fpath in r.get("figures", []):
            L.append(f"- figure: {fpath}")
        L.append("")
    if cmp:
        L += ["## Comparisons between runs", ""]
        for k, v in cmp.items():
            L.append(f"- {k}: " + json.dumps(rounded(v)))
        L.append("")
    return "\n".join(L)


def main(argv=None):
    """Runs the chosen groups --jobs at a time, writing the results after every finished run."""
    ap = arg_parser(__doc__)
    ap.add_argument("--only", nargs="+", choices=sorted(GROUPS), default=sorted(GROUPS))
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--skip", nargs="*", default=[], help="runs to leave out, by their label, "
                    "e.g. 'solitary_wave --ny 31'")
    ap.add_argument("--from-dir", default=None, help="reuse the outputs (FILE.h5 and "
                    "FILE.summary.json, named as this script names them) found in this directory "
                    "instead of running those commands again")
    ap.add_argument("--merge", action="store_true", help="keep the runs (and the cross-run "
                    "figures) of the existing JSON that this invocation does not run again, so "
                    "one long run can be added to the published tables without redoing the rest")
    a = ap.parse_args(argv)
    table = QUICK if a.quick else GROUPS
    jobs = [j for g in a.only for j in table[g] if not a.skip or label(j[0], j[1]) not in a.skip]
    jobs.sort(key=lambda j: -j[3])
    os.makedirs(a.out, exist_ok=True)
    figdir = os.path.join(a.out, "figures")
    os.makedirs(figdir, exist_ok=True)
    work = tempfile.mkdtemp(prefix="isph_mb_")
    stem = "moving_boundaries_quick" if a.quick else "moving_boundaries"
    runs = []
    kept, kept_cmp = [], {}
    jpath = os.path.join(a.out, stem + ".json")
    if a.merge and os.path.exists(jpath):
        old = json.load(open(jpath))
        now = {label(j[0], j[1]) for j in jobs}
        kept = [r for r in old["runs"] if label(r["case"], r["args"]) not in now]
        kept_cmp = old.get("comparisons", {})
    # the full table's order (longest first), whatever subset runs now
    order = {label(j[0], j[1]): k for k, j in enumerate(
        sorted((j for g in sorted(GROUPS) for j in table[g]), key=lambda j: -j[3]))}

    def write():
        """The JSON and markdown so far: after every finished run, so a long study can be read
        as it goes."""
        done = sorted(runs + kept, key=lambda r: order.get(label(r["case"], r["args"]), len(order)))
        cmp = merged(kept_cmp, comparisons(done))
        # through JSON once: numpy scalars become floats, as json.dump(default=float) gave
        data = json.loads(json.dumps({"runs": [{k: v for k, v in r.items() if k != "_hist"}
                                               for r in done], "comparisons": cmp},
                                     default=float))
        write_json(jpath, data)
        write_md(os.path.join(a.out, stem + ".md"), tables(done, cmp))
        return done, cmp
    try:
        with ThreadPoolExecutor(max_workers=a.jobs) as ex:
            for fut in as_completed([ex.submit(run_one, j, work, figdir, a.from_dir)
                                     for j in jobs]):
                runs.append(fut.result())
                write()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(tables(*write()))
    return 0 if all(r["returncode"] == 0 for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
