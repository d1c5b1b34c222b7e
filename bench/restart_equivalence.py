"""Restart equivalence (issue 7 acceptance): how far a restarted run ends from the uninterrupted
one, for the dam break and the swaying sloshing tank.

For each case a fixed-step run of 2N steps on one rank is the reference. Then:

* serial restart: N steps with a checkpoint at the end, restarted on one rank for N more, same
  options: expected bitwise equal (the checkpoint holds the whole state);
* 2 -> 1 and 1 -> 2 ranks: the first N steps on one number of ranks, the rest on the other.
  The distributed matrix is the same but PETSc sums in another order, so the answers agree to
  the solver tolerance: these runs use -ksp_rtol 1e-12, and the differences are rounding
  amplified by the flow over the N steps;
* the uninterrupted run on 2 ranks, to show what the number of ranks alone does to that
  amplification (after an impact the flow is chaotic, and rounding grows to particle-scale
  differences whether or not the run was restarted).

Reported per run: max |dx| / dx, max |du| / sqrt(g h), max |dp| / (rho g h) over all particles
(matched by gid), and the largest difference of the wall-pressure probe history.

    python bench/restart_equivalence.py           # about 2 min on 2 cores
    python bench/restart_equivalence.py --quick   # fewer steps

Writes bench/results/restart_equivalence{,_quick}.{json,md}.
"""
import math
import os
import tempfile

import h5py
import numpy as np

from harness import MpirunNotFound, arg_parser, md_table, run_isph, write_results

G = 9.81


def cases(quick):
    """(name, CLI arguments, dt, h, dx, N) of the two cases."""
    n = 10 if quick else 200
    # (name, CLI arguments without --t-end, dt [s], length scale h [m], dx [m], N)
    hb, hs = 0.6, 0.12
    return [("dam_break 20x40", ["dam_break", "--dx", "0.03", "--dt-star", "0.008"],
             0.008 * math.sqrt(hb / G), hb, 0.03, n),
            ("sloshing ny 10", ["sloshing", "--ny", "10", "--dt-star", "0.008"],
             0.008 * math.sqrt(hs / G), hs, hs / 10, n)]


def launch(ranks, args, path):
    """The run's output path, or None if mpirun is not installed; a failed run is an error."""
    d, name = os.path.split(os.path.splitext(path)[0])
    try:
        return run_isph(args, name, d, ranks=ranks).output
    except MpirunNotFound:
        return None


def state(path):
    """The final particles of an output file, sorted by gid, with its probe p1 and step."""
    with h5py.File(path) as f:
        g = f["particles"]
        o = np.argsort(g["gid"][...])
        s = {k: g[k][...][o] for k in ("gid", "position", "velocity", "pressure")}
        s["p1"] = f["probes"]["p1"][...]
        s["steps"] = int(f["meta"].attrs["step"])
    return s


def compare(a, b, dx, h):
    """How far state ``b`` ends from the reference ``a``, scaled by dx, sqrt(g h), rho g h."""
    if a["steps"] != b["steps"]:
        raise RuntimeError(f"the restarted run took {b['steps']} steps, the reference "
                           f"{a['steps']}: the comparison would not be at the same time")
    if not np.array_equal(a["gid"], b["gid"]):
        return {"same_particles": False}
    bitwise = all(np.array_equal(a[k], b[k]) for k in ("position", "velocity", "pressure", "p1"))
    rgh = 1000.0 * G * h
    return {"same_particles": True, "bitwise": bool(bitwise), "steps": b["steps"],
            "dx_max_over_dx": float(np.abs(a["position"] - b["position"]).max() / dx),
            "du_max_over_sqrt_gh": float(np.abs(a["velocity"] - b["velocity"]).max()
                                         / math.sqrt(G * h)),
            "dp_max_over_rho_g_h": float(np.abs(a["pressure"] - b["pressure"]).max() / rgh),
            "dp1_max_over_rho_g_h": float(np.abs(a["p1"] - b["p1"]).max() / rgh)}


def main(argv=None):
    """Every case's reference, its 2-rank run and its three restarts, then the table."""
    a = arg_parser(__doc__).parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as work:
        for name, args, dt, h, dx, n in cases(a.quick):
            pj = lambda *p: os.path.join(work, "_".join(p).replace(" ", "_") + ".h5")
            base = args + ["-ksp_rtol", "1e-12"]
            t2 = repr(2 * n * dt)
            refpath = launch(1, base + ["--t-end", t2], pj(name, "ref"))
            ref = state(refpath)
            # the first part ends at the reference's own time after N steps (the sum of its
            # steps, not N dt): so its last step is a whole one, as in the reference
            with h5py.File(refpath) as f:
                st = f["steps"]
                t1 = repr(float(st["time"][...][st["step"][...] == n][0]))
            # what the number of ranks alone does: the uninterrupted run on 2 ranks
            two = launch(2, base + ["--t-end", t2], pj(name, "two"))
            r = {"case": name, "ranks": "2, no restart", "restart_step": None}
            r.update(compare(ref, state(two), dx, h) if two else {"skipped": "mpirun not found"})
            rows.append(r)
            for first, second in ((1, 1), (2, 1), (1, 2)):
                tag = f"{first}to{second}"
                r = {"case": name, "ranks": tag, "restart_step": n}
                half = launch(first, base + ["--t-end", t1], pj(name, tag, "a"))
                end = half and launch(second, base + ["--t-end", t2, "--restart",
                                                      os.path.splitext(half)[0] + ".checkpoint.h5"],
                                      pj(name, tag, "b"))
                r.update(compare(ref, state(end), dx, h) if end else
                         {"skipped": "mpirun not found"})
                rows.append(r)
                print(r, flush=True)
    write_results(a.out, "restart_equivalence_quick" if a.quick else "restart_equivalence",
                  {"rows": rows}, table(rows, a.quick))


def table(rows, quick):
    """The markdown: a row per comparison (or why it was skipped)."""
    cells = []
    for r in rows:
        if "skipped" in r:
            cells.append([r["case"], r["ranks"], "-", "-", f"skipped: {r['skipped']}",
                          None, None, None, None])
            continue
        cells.append([r["case"], r["ranks"], r["restart_step"] or "-", r["steps"],
                      "yes" if r["bitwise"] else "no", f"{r['dx_max_over_dx']:.1e}",
                      f"{r['du_max_over_sqrt_gh']:.1e}", f"{r['dp_max_over_rho_g_h']:.1e}",
                      f"{r['dp1_max_over_rho_g_h']:.1e}"])
    L = ["# Restart equivalence" + (" - quick" if quick else ""), "",
         "Regenerate with `python bench/restart_equivalence.py" + (" --quick" if quick else "")
         + "`. A fixed-step run of 2N steps on one rank against N steps, a checkpoint, and N "
         "more from it (ranks: before -> after the restart); -ksp_rtol 1e-12; particles "
         "matched by gid. Differences scaled by dx, sqrt(g h) and rho g h (h: column height "
         "or fill depth).", "",
         md_table(["case", "ranks", "restart at step", "steps", "bitwise", "max dx / dx",
                   "max du / sqrt(gh)", "max dp / (rho g h)", "probe p1 max diff / (rho g h)"],
                  cells)]
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    main()
