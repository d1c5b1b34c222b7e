#!/usr/bin/env python3
"""The summation density's bias on particle arrangements that hold the same volume (issue 17).

The density term of the mixed source pushes particles apart wherever rho* = sum_j m_j W_ij is
above rho0. This measures how far rho* departs from rho0 where the fluid is not compressed at
all, with the code's own kernel and smoothing length (the runs' defaults: cubic spline,
h = 1.3 dx):

  jitter   a periodic lattice of spacing dx whose particles are displaced by independent
           uniform offsets in [-a, a] dx on each axis: the same number of particles in the same
           area, so the same volume; the mean and rms of rho*/rho0 - 1 over the particles;
  sheared  the lattice stretched to spacings s dx along x and dx / s along y (area kept): a
           flow that stretches the fluid without compressing it;
  wall     the first fluid row next to a bed of three rows of wall particles at spacing dx
           (the code's walls), the fluid in rows of spacings s dx by dx / s, at the gap to the
           bed's top row that keeps the area (dx/2 + dx / (2 s): the wall surface stays dx/2
           above that row), and 0.06 dx closer.

    python bench/density_bias.py            # writes bench/results/density_bias.{json,md}
    python bench/density_bias.py --quick    # fewer jittered samples (a smoke test)
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from harness import arg_parser, md_table, write_results  # noqa: E402

H_FACTOR = 1.3
JITTERS = (0.05, 0.1, 0.2)
STRETCHES = (1.05, 1.1, 1.13, 1.2)


def kernel_sums(points, targets, h, period=None):
    """sum_j W(|x_i - x_j|, h) dx^2 (dx = 1) for each of ``targets`` over ``points``, with the
    code's cubic spline; ``period`` makes the box periodic."""
    from isph_petsc.kernels.sph import CUBIC_SPLINE, kernel_value
    out = np.empty(len(targets))
    for k, x in enumerate(targets):
        d = points - x
        if period is not None:
            d -= period * np.round(d / period)
        r = np.hypot(d[:, 0], d[:, 1])
        out[k] = sum(kernel_value(CUBIC_SPLINE, float(v), h) for v in r[r < 2.0 * h])
    return out


def lattice(n, sx=1.0, sy=1.0):
    """An n x n lattice of spacings sx, sy."""
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    return np.stack([i.ravel() * sx, j.ravel() * sy], axis=1).astype(float)


def jitter_rows(n, samples, rng, h):
    """Mean and rms of rho*/rho0 - 1 over ``samples`` interior particles of a periodic n x n
    lattice, for each jitter amplitude."""
    g = lattice(n)
    ref = kernel_sums(g, g[:1], h, period=n)[0]
    rows = []
    for a in JITTERS:
        x = g + rng.uniform(-a, a, g.shape)
        e = kernel_sums(x, x[:samples], h, period=n) / ref - 1.0
        rows.append({"jitter": a, "mean": float(e.mean()), "rms": float(np.sqrt(np.mean(e * e))),
                     "samples": samples})
    return rows, ref


def sheared_rows(ref, h):
    rows = []
    for s in STRETCHES:
        g = lattice(17, s, 1.0 / s)
        centre = g[len(g) // 2]
        rows.append({"stretch": s, "error": float(kernel_sums(g, centre[None], h)[0] / ref - 1.0)})
    return rows


def wall_sum(gap, s, h):
    """Kernel sum at a first-row fluid particle (x = 0, height gap above the bed's top row)."""
    fluid = np.array([[i * s, gap + k / s] for k in range(8) for i in range(-9, 10)])
    wall = np.array([[i * 1.0, -k * 1.0] for k in range(3) for i in range(-9, 10)])
    return kernel_sums(np.vstack([fluid, wall]), np.array([[0.0, gap]]), h)[0]


def wall_rows(h):
    ref = wall_sum(1.0, 1.0, h)
    rows = []
    for s in STRETCHES:
        gap = 0.5 + 0.5 / s
        rows.append({"stretch": s, "gap": gap,
                     "error_area_kept": float(wall_sum(gap, s, h) / ref - 1.0),
                     "error_0.06_closer": float(wall_sum(gap - 0.06, s, h) / ref - 1.0)})
    return rows


def main(argv=None):
    ap = arg_parser(__doc__, quick="fewer jittered samples")
    a = ap.parse_args(argv)
    rng = np.random.default_rng(20261219)
    h = H_FACTOR
    jit, ref = jitter_rows(40, 60 if a.quick else 600, rng, h)
    she, wal = sheared_rows(ref, h), wall_rows(h)
    md = "\n".join([
        "# Summation density's bias at constant volume (issue 17)", "",
        "Regenerate with `python bench/density_bias.py`. Cubic spline, h = 1.3 dx; "
        "rho*/rho0 - 1 where no volume has changed.", "",
        "## Jittered lattice (periodic, 40 x 40)", "",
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
    write_results(a.out, stem, {"jitter": jit, "stretched": she, "wall": wal, "h_factor": h},
                  md)


if __name__ == "__main__":
    main()
