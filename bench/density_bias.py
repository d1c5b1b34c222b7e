#!/usr/bin/env python3
"""The summation density's bias on particle arrangements that hold the same volume (issue 17).

The density term of the mixed source pushes particles apart wherever rho* = sum_j m_j W_ij is
above rho0. This measures how far rho* departs from rho0 where the fluid is not compressed at
all, with the code's own estimator (kernels.gradients.summation_density over
kernels.neighbours lists) and the runs' kernel and smoothing length (cubic spline, h = 1.3 dx):

  jitter   a lattice of spacing dx whose particles are displaced by independent
           uniform offsets in [-a, a] dx on each axis: the same number of particles in the same
           area, so the same volume; the mean and rms of rho*/rho0 - 1 over its interior;
  sheared  the lattice stretched to spacings s dx along x and dx / s along y (area kept): a
           flow that stretches the fluid without compressing it;
  wall     the first fluid row next to a bed of three rows of wall particles at spacing dx
           (the code's walls), the fluid in rows of spacings s dx by dx / s, at the gap to the
           bed's top row that keeps the area (dx/2 + dx / (2 s): the wall surface stays dx/2
           above that row), and 0.06 dx closer.

    python bench/density_bias.py            # writes bench/results/density_bias.{json,md}
    python bench/density_bias.py --quick    # a smaller jittered lattice (a smoke test)
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from harness import arg_parser, md_table, write_results  # noqa: E402

H_FACTOR = 1.3
JITTERS = (0.05, 0.1, 0.2)
STRETCHES = (1.05, 1.1, 1.13, 1.2)


def rho_ratio(points, targets, h):
    """rho*/rho0 at the particles ``targets`` (indices into ``points``, dx = 1, unit volumes)
    with the code's own estimator: kernels.gradients.summation_density over
    kernels.neighbours.neighbour_csr lists, cubic spline."""
    from isph_petsc.kernels.gradients import summation_density
    from isph_petsc.kernels.neighbours import neighbour_csr
    from isph_petsc.kernels.sph import CUBIC_SPLINE, SUPPORT
    indptr, indices = neighbour_csr(points, SUPPORT * h)
    out = np.empty(len(points))
    summation_density(points, np.ones(len(points)), 1.0, indptr, indices, h, CUBIC_SPLINE, out)
    return out[targets]


def lattice(n, sx=1.0, sy=1.0):
    """An n x n lattice of spacings sx, sy."""
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    return np.stack([i.ravel() * sx, j.ravel() * sy], axis=1).astype(float)


def interior(x, margin):
    """Indices of the points at least ``margin`` inside the bounding box of ``x``."""
    lo, hi = x.min(axis=0) + margin, x.max(axis=0) - margin
    return np.flatnonzero(np.all((x >= lo) & (x <= hi), axis=1))


def jitter_rows(n, rng, h):
    """Mean and rms of rho*/rho0 - 1 over the particles of an n x n lattice at least 2h + 1 dx
    inside its edges (full kernel support whatever the jitter), for each jitter amplitude; the
    reference is the unjittered lattice's interior value."""
    g = lattice(n)
    inner = interior(g, 2.0 * h + 1.0)
    ref = rho_ratio(g, inner[:1], h)[0]
    rows = []
    for a in JITTERS:
        x = g + rng.uniform(-a, a, g.shape)
        e = rho_ratio(x, inner, h) / ref - 1.0
        rows.append({"jitter": a, "mean": float(e.mean()), "rms": float(np.sqrt(np.mean(e * e))),
                     "samples": int(inner.size)})
    return rows, ref


def sheared_rows(ref, h):
    """rho*/rho0 - 1 at the centre of a lattice stretched to s dx by dx / s, per stretch s."""
    rows = []
    for s in STRETCHES:
        g = lattice(17, s, 1.0 / s)
        rows.append({"stretch": s, "error": float(rho_ratio(g, [len(g) // 2], h)[0] / ref - 1.0)})
    return rows


def wall_sum(gap, s, h):
    """rho*/rho0 at a first-row fluid particle (x = 0, height gap above the bed's top row):
    fluid rows of spacings s by 1/s above, three wall rows of spacing 1 below."""
    fluid = [[i * s, gap + k / s] for k in range(8) for i in range(-9, 10)]
    wall = [[i * 1.0, -k * 1.0] for k in range(3) for i in range(-9, 10)]
    return rho_ratio(np.array(fluid + wall), [9], h)[0]       # fluid row 0, i = 0


def wall_rows(h):
    """The first row's rho*/rho0 - 1 at the gap that keeps the area and 0.06 dx closer, per
    stretch s, relative to the unstretched lattice at gap 1."""
    ref = wall_sum(1.0, 1.0, h)
    rows = []
    for s in STRETCHES:
        gap = 0.5 + 0.5 / s
        rows.append({"stretch": s, "gap": gap,
                     "error_area_kept": float(wall_sum(gap, s, h) / ref - 1.0),
                     "error_0.06_closer": float(wall_sum(gap - 0.06, s, h) / ref - 1.0)})
    return rows


def main(argv=None):
    ap = arg_parser(__doc__, quick="a 30 x 30 jittered lattice instead of 100 x 100")
    a = ap.parse_args(argv)
    rng = np.random.default_rng(20261219)
    h = H_FACTOR
    n = 30 if a.quick else 100
    jit, ref = jitter_rows(n, rng, h)
    she, wal = sheared_rows(ref, h), wall_rows(h)
    md = "\n".join([
        "# Summation density's bias at constant volume (issue 17)", "",
        "Regenerate with `python bench/density_bias.py`. Cubic spline, h = 1.3 dx; "
        "rho*/rho0 - 1 where no volume has changed.", "",
        f"## Jittered lattice ({n} x {n}, particles at least 2h + dx inside its edges)", "",
        md_table(["jitter [dx]", "mean", "rms", "particles"],
                 [[f"±{r['jitter']}", f"{r['mean']:+.4f}", f"{r['rms']:.4f}", r["samples"]]
                  for r in jit]), "",
        "## Lattice stretched at constant area (s dx by dx / s)", "",
        md_table(["s", "error"], [[r["stretch"], f"{r['error']:+.4f}"] for r in she]), "",
        "## First row over the bed, fluid stretched at constant area", "",
        md_table(["s", "gap that keeps the area [dx]", "error", "error 0.06 dx closer"],
                 [[r["stretch"], f"{r['gap']:.3f}", f"{r['error_area_kept']:+.4f}",
                   f"{r['error_0.06_closer']:+.4f}"] for r in wal])])
    stem = "density_bias_quick" if a.quick else "density_bias"
    write_results(a.out, stem, {"jitter": jit, "stretched": she, "wall": wal, "h_factor": h,
                                "lattice": n},
                  md)


if __name__ == "__main__":
    main()
