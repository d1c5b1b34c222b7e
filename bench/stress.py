"""Stability stress suite (issue 7, item 1): each scenario runs the command line and passes or
fails on stated physical criteria, read from its summary and HDF5 output.

Criteria (every scenario): the run ends at t_end with exit 0 (no NaN, no collapse of the time
step), and lost particles are at most 1 % of the fluid (volume within 1 %). Then per scenario:

* still water (hydrostatic): pressure within 1 % of rho g h of the hydrostatic value at the end;
  no particle lost; largest speed of any step below 1e-3 sqrt(g h) (spurious flow); mean
  height of the free-surface particles within 0.1 dx of its start (surface drift).
* jittered still water: no energy created, E(t) - E(0) <= 1e-3 of rho g A h / 2 (A the water's
  area; E = kinetic + potential energy of the fluid particles at every step, from the /steps
  energy budget, the energy of removed particles added back); the last snapshot's 99th
  percentile speed below 0.05 sqrt(g h) (the jitter relaxes, it does not grow).
* dam break (fixed step sweep): no energy created, E(t) - E(0) + E_removed <= 1 % of the
  potential energy the collapse can release, rho g A (h - A / w) / 2, at every step.
* sloshing (fixed step sweep and 20 forcing periods): the walls feed energy in, so the bound is
  on speeds: the 99th percentile particle speed in every snapshot below 2 sqrt(g d), twice the
  long-wave speed of the fill (a runaway spray particle shows in u_max, reported, not here).
* sealed full tank (still water with a roof, no free surface): the pressure is fixed only up to
  a constant, so every step's matrix must have exactly one pinned block; then as still water,
  |p - rho g (h - y) - c| <= 1 % rho g h with c the mean offset, and speeds < 1e-3 sqrt(g h).
* a droplet with no neighbours (one particle released above still water): it must fall
  freely until it comes within a kernel support of the surface. The scheme integrates a
  constant acceleration exactly (u* = u + g dt, x = x + dt (u + u*) / 2, no pressure force on
  a lone particle), so the bound is rounding: |y - (Y - g t^2 / 2)| <= 1e-9 m.
* time-step limit: the fixed-step sweep (dt* = dt sqrt(g/h)) and the adaptive sweep (--courant
  C, dt = C dx / u_max) of the dam break and sloshing at two resolutions, each judged by the
  criteria above; the stable limit is the largest value below which every run passes.
* solver failure: -ksp_max_it 5 must be caught: with the LU fallback the run completes and
  counts every fallback; without it (-isph_no_direct_fallback) the run stops with exit 3 and a
  message naming DIVERGED_MAX_IT.

The nominal Courant numbers are C = dt u_ref / dx with u_ref = 2 sqrt(g h) for the dam break
(the surge front's speed) and sqrt(g d) for sloshing; C95 is the 95th percentile over the steps
of dt u_max / dx, with u_max the fastest particle.

    python bench/stress.py                 # every scenario (about 50 min)
    python bench/stress.py --quick         # short versions (about 1 min)
    python bench/stress.py --keep-dir DIR  # keep the outputs in DIR; reuse those already there

Writes bench/results/stress{,_quick}.{json,md}.
"""
import math
import json
import os
import re
import tempfile

import h5py
import numpy as np

from harness import arg_parser, md_table, run_isph, write_results

G = 9.81
FLUID = 0


def scenarios(quick):
    """(name, kind, command arguments, extra) per scenario."""
    out = []
    steps = 500 if quick else 10000
    out.append((f"still_water_{steps}_steps", "still",
                ["still_water", "--ny", "20", "--dt", "0.0025", "--t-end", repr(steps * 0.0025),
                 "--snapshot-every", repr(steps * 0.0025 / 20)], {"h": 0.5}))
    for j in ((0.2,) if quick else (0.1, 0.2, 0.3)):
        n = 100 if quick else 400
        out.append((f"still_water_jitter_{j:g}", "jitter",
                    ["still_water", "--ny", "20", "--jitter", f"{j:g}", "--dt", "0.0025",
                     "--t-end", repr(n * 0.0025), "--snapshot-every", repr(n * 0.0025 / 20)],
                    {"h": 0.5}))
    n = 40 if quick else 400
    out.append(("closed_full_tank", "closed",
                ["still_water", "--ny", "20", "--closed", "true", "--dt", "0.0025", "--t-end",
                 repr(n * 0.0025), "--snapshot-every", repr(n * 0.0025 / 20)], {"h": 0.5}))
    out.append(("droplet_no_neighbours", "droplet",
                ["still_water", "--ny", "20", "--droplet", "0.5,0.8", "--dt", "0.0025",
                 "--t-end", "0.25" if quick else "0.4"], {"h": 0.5, "X": 0.5, "Y": 0.8}))
    if not quick:
        # the remedy the blow-up message names for a disordered start: shifting on
        out.append(("still_water_jitter_0.3_shifting_2", "jitter",
                    ["still_water", "--ny", "20", "--jitter", "0.3", "--shifting", "2", "--dt",
                     "0.0025", "--t-end", "1.0", "--snapshot-every", "0.05"], {"h": 0.5}))
    h_b = 0.6
    dam_dts = (0.008, 0.032) if quick else (0.008, 0.016, 0.024, 0.032, 0.048, 0.064, 0.096, 0.128,
                                            0.192)
    dam_cs = (1.0,) if quick else (0.25, 0.5, 1.0, 1.5, 2.0)     # --courant <= 2
    for n in ((10,) if quick else (20, 40)):
        t_end = (4.0 if quick else 8.0) * math.sqrt(h_b / G)
        dam = {"h": h_b, "l": 1.2, "w": 5.366 * h_b, "n": n}
        for ds in dam_dts:
            out.append((f"dam_break_{n}_dtstar_{ds:g}", "dam",
                        ["dam_break", "--dx", repr(h_b / n), "--dt-star", f"{ds:g}", "--t-end",
                         repr(t_end), "--checkpoint-interval", "0"],
                        dict(dam, C=2 * ds * n, sweep=(f"dam_break {n}x{2 * n}", "dt*", ds))))
        for c in dam_cs:
            out.append((f"dam_break_{n}_courant_{c:g}", "dam",
                        ["dam_break", "--dx", repr(h_b / n), "--courant", f"{c:g}", "--t-end",
                         repr(t_end), "--checkpoint-interval", "0"],
                        dict(dam, sweep=(f"dam_break {n}x{2 * n}", "courant", c))))
    d = 0.12
    for ny in ((10,) if quick else (10, 20)):
        for ds in ((0.008, 0.032) if quick else (0.008, 0.016, 0.032, 0.064, 0.128)):
            out.append((f"sloshing_{ny}_dtstar_{ds:g}", "slosh",
                        ["sloshing", "--ny", str(ny), "--dt-star", f"{ds:g}", "--t-end",
                         "1.5" if quick else "3", "--checkpoint-interval", "0"],
                        {"d": d, "C": ds * ny, "sweep": (f"sloshing ny {ny}", "dt*", ds)}))
        for c in (() if quick else (0.25, 0.5, 1.0, 1.5, 2.0)):
            out.append((f"sloshing_{ny}_courant_{c:g}", "slosh",
                        ["sloshing", "--ny", str(ny), "--courant", f"{c:g}", "--t-end", "3",
                         "--checkpoint-interval", "0"],
                        {"d": d, "sweep": (f"sloshing ny {ny}", "courant", c)}))
    if not quick:
        # snapshots every 0.075 s as in the 3 s runs (the speed criterion reads snapshots)
        out.append(("sloshing_long", "slosh", ["sloshing", "--ny", "20", "--t-end", "30",
                                               "--snapshot-every", "0.075"],
                    {"d": d, "C": 0.008 * 20}))
        out.append(("solitary_wave_18", "solitary", ["solitary_wave", "--ny", "18"], {}))
    out.append(("ksp_max_it_5_with_fallback", "fallback",
                ["dam_break", "--dx", "0.06", "--t-end", "0.1", "-ksp_max_it", "5"], {}))
    out.append(("ksp_max_it_5_no_fallback", "nofallback",
                ["dam_break", "--dx", "0.06", "--t-end", "0.1", "-ksp_max_it", "5",
                 "-isph_no_direct_fallback"], {}))
    return out


def energies(path):
    """The fluid's energy budget at every step from /steps (isph_petsc.energy): the time and
    what the scheme created, E - E0 + E_removed - W [J/m] (removed particles and the walls'
    and frame's work included), with E - E0 itself; from the snapshots, the 99th-percentile
    and largest speed and the mean height of the free-surface particles."""
    with h5py.File(path) as f:
        rho0 = float(f["meta"].attrs["rho0"])
        dx = float(f["meta"].attrs["dx"])
        out = {"p99": [], "umax": [], "surface": []}
        for k in sorted(f["snapshots"]):
            g = f["snapshots"][k]
            fl = g["kind"][...] == FLUID
            x, u = g["position"][...][fl], g["velocity"][...][fl]
            speed = np.sqrt((u ** 2).sum(axis=1))
            out["p99"].append(float(np.percentile(speed, 99)))
            out["umax"].append(float(speed.max()))
            fs = g["free_surface"][...][fl].astype(bool)
            out["surface"].append(float(x[fs, 1].mean()) if fs.any() else math.nan)
        steps = f["steps"]
        col = {k: steps[k][...] for k in ("time", "e_kinetic", "e_potential", "de_total",
                                          "w_walls", "w_frame", "e_removed", "dt", "u_max")}
        cn = col["dt"] * col["u_max"] / dx
    e = col["e_kinetic"] + col["e_potential"]
    e0 = e[0] - col["de_total"][0]
    out = {k: np.array(v) for k, v in out.items()}
    out["time"] = col["time"]
    out["change"] = e - e0
    out["created"] = (e - e0 + np.cumsum(col["e_removed"])
                      - np.cumsum(col["w_walls"] + col["w_frame"]))
    return out, dx, rho0, cn


def judge_solver_failure(kind, rc, err, path):
    """The solver-failure scenarios: with the LU fallback ("fallback") the run completes and
    counts its fallbacks; without it ("nofallback") it stops with exit 3 naming the reason."""
    if kind == "nofallback":
        m = re.search(r"did not converge: (\w+) after (\d+)", err)
        return [("stops with exit 3 naming the reason", f"exit {rc}, "
                 f"{m.group(1) if m else err.strip()[-80:]}",
                 rc == 3 and m is not None and m.group(1) == "DIVERGED_MAX_IT")], {}
    s = json.load(open(os.path.splitext(path)[0] + ".summary.json"))
    fb, n = s["solver"]["direct_fallbacks"], s["steps"]
    return [("completes, every failed solve counted as an LU fallback",
             f"exit {rc}, {fb} fallbacks in {n} solves", rc == 0 and fb > 0)], {"fallbacks": fb}


def judge_droplet(extra, path, dx):
    """The lone droplet's free fall while it is more than a kernel support above the water."""
    with h5py.File(path) as f:
        t = f["probes"]["time"][...]
        y = f["probes"]["droplet_y"][...]
        hs = float(json.loads(f["meta"].attrs["numerics"])["h_factor"]) * dx
    exact = extra["Y"] - 0.5 * G * t ** 2
    free = y > extra["h"] + 2.0 * hs          # more than a support above the surface
    dev = float(np.abs(y - exact)[free].max())
    return [("free fall while isolated: |y - (Y - g t^2/2)| <= 1e-9 m",
             f"{dev:.1e} m over {int(free.sum())} steps", dev <= 1e-9 and free.sum() > 10)], \
        {"free_fall_error": dev, "isolated_steps": int(free.sum())}


def judge(kind, extra, rc, err, path):
    """[(criterion, measured, passed)] and a few figures."""
    if kind == "fallback" or kind == "nofallback":
        return judge_solver_failure(kind, rc, err, path)
    crit = []
    crit.append(("ends at t_end, exit 0 (no NaN, no collapse)", f"exit {rc}"
                 + (f": {err.strip().splitlines()[-1][:120]}" if rc and err.strip() else ""), rc == 0))
    if rc != 0:
        return crit, {}
    s = json.load(open(os.path.splitext(path)[0] + ".summary.json"))
    ts = s.get("time_stepping", {})
    lost = ts.get("lost_particles", 0)
    n0 = s["n_fluid"] + lost
    crit.append(("lost particles <= 1 % of the fluid", f"{lost} ({100 * lost / n0:.2f} %)",
                 lost <= 0.01 * n0))
    e, dx, rho0, cn = energies(path)
    figs = {"u_max": ts.get("u_max"), "C95": float(np.percentile(cn, 95)) if cn.size else None,
            "steps": s["steps"], "wall_time_s": s["wall_time_s"],
            "lost": lost, "density_error_rms_mean": ts.get("density_error_rms_mean")}
    if kind == "closed":
        h = extra["h"]
        with h5py.File(path) as f:
            pinned = f["steps"]["pinned_blocks"][...]
        crit.append(("one pinned block in every step's matrix (no free surface)",
                     f"{int(pinned.min())}-{int(pinned.max())} in {pinned.size} steps",
                     bool((pinned == 1).all())))
        perr = s["metrics"]["p_error_max_rel"]
        crit.append(("|p - rho g (h - y) - c| <= 1 % rho g h at the end", f"{perr:.2e}",
                     perr <= 0.01))
        um = max(float(e["umax"].max()), ts.get("u_max", 0.0))
        crit.append(("max speed < 1e-3 sqrt(g h)", f"{um:.2e} m/s = {um / math.sqrt(G * h):.1e} "
                     "sqrt(g h)", um < 1e-3 * math.sqrt(G * h)))
        figs.update(p_error=perr, max_speed=um, pinned=int(pinned.max()))
    elif kind == "droplet":
        c, f = judge_droplet(extra, path, dx)
        crit += c
        figs.update(f)
    elif kind == "still":
        h = extra["h"]
        perr = s["metrics"]["p_error_max_rel"]
        crit.append(("|p - rho g (h - y)| <= 1 % rho g h at the end", f"{perr:.2e}", perr <= 0.01))
        crit.append(("no particle lost", str(lost), lost == 0))
        um = max(float(e["umax"].max()), ts.get("u_max", 0.0))     # every step's fastest
        crit.append(("max speed < 1e-3 sqrt(g h)", f"{um:.2e} m/s = {um / math.sqrt(G * h):.1e} "
                     "sqrt(g h)", um < 1e-3 * math.sqrt(G * h)))
        drift = abs(e["surface"][-1] - e["surface"][0]) / dx
        crit.append(("free-surface drift < 0.1 dx", f"{drift:.3f} dx", drift < 0.1))
        figs.update(surface_drift_dx=drift, p_error=perr, max_speed=um)
    elif kind == "jitter":
        h = extra["h"]
        area = s["n_fluid"] * dx * dx
        scale = rho0 * G * area * h / 2
        gain = float(max(e["created"].max(), 0.0) / scale)
        crit.append(("E(t) - E(0) <= 1e-3 rho g A h / 2", f"{gain:+.2e}", gain <= 1e-3))
        p99 = float(e["p99"][-1])
        crit.append(("last p99 speed < 0.05 sqrt(g h)", f"{p99 / math.sqrt(G * h):.2e} sqrt(g h)",
                     p99 < 0.05 * math.sqrt(G * h)))
        figs.update(energy_gain=gain, p99_end=p99)
    elif kind == "dam":
        h, l, w = extra["h"], extra["l"], extra["w"]
        area = l * h
        avail = rho0 * G * area * (h - area / w) / 2
        gain = float(max(e["created"].max(), 0.0) / avail)
        crit.append(("E(t) - E(0) + E_removed <= 1 % of the releasable energy", f"{gain:+.2e}",
                     gain <= 0.01))
        figs.update(energy_gain=gain, C_nominal=extra.get("C"),
                    energy_left=float(e["change"][-1] / avail))
    elif kind == "slosh":
        d = extra["d"]
        p99 = float(e["p99"].max())
        crit.append(("p99 speed in every snapshot < 2 sqrt(g d)",
                     f"{p99 / math.sqrt(G * d):.2f} sqrt(g d)", p99 < 2 * math.sqrt(G * d)))
        figs.update(p99_max=p99, C_nominal=extra.get("C"))
        m = s["metrics"]
        if "p1_impact_interval_max_rel_err" in m:
            figs["impact_interval_max_rel_err"] = m["p1_impact_interval_max_rel_err"]
    return crit, figs


def limits(rows):
    """Per swept family (case and resolution, fixed or adaptive step): the values run, those
    that pass every criterion, the largest of them, and each failure with what failed. The
    failures need not sit above the limit: energy creation is worst at the smallest steps."""
    fam = {}
    for r in rows:
        sw = r.get("sweep")
        if sw:
            fam.setdefault((sw[0], sw[1]), []).append((sw[2], r))
    out = []
    for (case, mode), runs in fam.items():
        runs.sort(key=lambda vr: vr[0])
        passing = [v for v, r in runs if r["passed"]]
        fails = []
        for v, r in runs:
            if not r["passed"]:
                short = lambda c: ("lost " if c.startswith("lost") else "energy " if
                                   c.startswith("E(t)") else "p99 speed " if
                                   c.startswith("p99") else "")
                bad = [short(c) + m for c, m, ok in r["criteria"] if not ok]
                fails.append({"value": v, "blew_up": not r["criteria"][0][2],
                              "failed": "; ".join(bad)})
        # the limit: the top of the unbroken run of passing values from the first that passes
        # (a pass above a failure is reported in "passing" but does not extend the limit)
        limit, started = None, False
        for v, r in runs:
            if r["passed"]:
                limit, started = v, True
            elif started:
                break
        out.append({"case": case, "mode": mode, "values": [v for v, _ in runs],
                    "passing": passing, "limit": limit,
                    "limit_is_top": limit is not None and limit == runs[-1][0],
                    "failures": fails})
    return out


def table(rows, quick):
    """The markdown: every criterion of every scenario, their figures, then the sweeps."""
    crit = [[r["name"] if i == 0 else "", c, m, "pass" if ok else "**FAIL**"]
            for r in rows for i, (c, m, ok) in enumerate(r["criteria"])]
    L = ["# Stability stress suite (issue 7, item 1)" + (" - quick" if quick else ""), "",
         "Regenerate with `python bench/stress.py" + (" --quick" if quick else "") + "`. "
         "Each row is one `isph-petsc run` (command in the JSON); the criteria are in the "
         "script's docstring. C: nominal Courant number; C95: 95th percentile of dt u_max/dx.",
         "", md_table(["scenario", "criterion", "measured", "pass"], crit), "",
         figures_table(rows)]
    lim = limits(rows)
    if lim:
        L += ["", "Time-step sweeps: fixed step (dt* = dt sqrt(g/h), h the column height or the "
              "fill depth) and adaptive step (--courant C, dt = C dx / u_max), each run judged "
              "by the criteria above. A failure is a blow-up only where it says so.", "",
              "The limit is the top of the unbroken run of passing values from the smallest "
              "that passes; '>=' where that is the largest value swept (for --courant, 2 is "
              "the largest the option takes).", "", limits_table(lim)]
    return "\n".join(L) + "\n"


def figures_table(rows):
    """A row per scenario: Courant numbers, speed, steps, lost particles, energy, wall time."""
    cells = []
    for r in rows:
        f = r["figures"]

        def g(k, fmt="{:.3g}"):
            """Figure ``k`` formatted, "-" if the run has none."""
            v = f.get(k)
            return "-" if v is None else fmt.format(v)
        cells.append([r["name"], g("C_nominal", "{:.2f}"), g("C95", "{:.2f}"), g("u_max"),
                      g("steps", "{}"), g("lost", "{}"), g("energy_gain", "{:+.2e}"),
                      g("wall_time_s", "{:.0f}")])
    return md_table(["scenario", "C", "C95", "u_max [m/s]", "steps", "lost", "energy gain",
                     "wall [s]"], cells)


def limits_table(lim):
    """A row per swept family: the values, those passing, the stable limit and the failures."""
    def values(vs):
        """The swept values, comma-separated, "none" if empty."""
        return ", ".join(f"{v:g}" for v in vs) or "none"
    cells = []
    for m in lim:
        top = ("none" if m["limit"] is None else
               (">= " if m["limit_is_top"] else "") + f"{m['limit']:g}")
        fl = "; ".join(f"{f['value']:g}: " + ("blow-up, " if f["blew_up"] else "")
                       + f["failed"] for f in m["failures"]) or "-"
        cells.append([m["case"], m["mode"], values(m["values"]), values(m["passing"]), top, fl])
    return md_table(["case", "step", "swept", "pass", "stable limit", "fails (measured)"], cells)


def main(argv=None):
    """Every scenario (or those of --only), judged, then stress{,_quick}.{json,md}."""
    ap = arg_parser(__doc__)
    ap.add_argument("--keep-dir", default=None)
    ap.add_argument("--only", nargs="*", default=None, help="scenario names (default: all)")
    a = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as work:
        for name, kind, args, extra in scenarios(a.quick):
            if a.only and name not in a.only:
                continue
            run = run_isph(args, name, a.keep_dir or work, reuse_dir=a.keep_dir, check=False)
            rc, err, path = run.returncode, run.stderr, run.output
            crit, figs = judge(kind, extra, rc, err, path)
            crit = [(c, m, bool(ok)) for c, m, ok in crit]
            rows.append({"name": name, "command": "isph-petsc run " + " ".join(args),
                         "criteria": crit, "figures": figs,
                         "passed": all(ok for _, _, ok in crit)})
            if "sweep" in extra:
                rows[-1]["sweep"] = list(extra["sweep"])
            print(f"{name}: {'pass' if rows[-1]['passed'] else 'FAIL'} "
                  + "; ".join(f"{c}: {m}" for c, m, _ in crit), flush=True)
    write_results(a.out, "stress_quick" if a.quick else "stress",
                  {"rows": rows, "limits": limits(rows)}, table(rows, a.quick))


if __name__ == "__main__":
    main()
