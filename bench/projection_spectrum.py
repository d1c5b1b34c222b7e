"""The projection's own amplification (issue 17): the linear map u* -> u^{n+1} of one
pressure step on frozen configurations of a dam break b run.

At the captured steps the run's configuration is held (positions r*, row kinds, neighbour
lists) and the map A = I - (dt/rho0) G L^-1 B of the fluid velocities is built column by
column with the code's own pieces: B the Rankine rows' velocity source (free-slip wall data
included, wall velocities and the density term held at the step's values, so only the linear
part is kept), L the Rankine matrix, G the correction's kernel-corrected gradient. An exact
projection is an orthogonal projector in the mass inner product: its eigenvalues are 0 and 1
and it never raises the kinetic energy. An eigenvalue |lambda| > 1 is a mode that every step
amplifies by |lambda| whatever dt is: the signature measured in the violent phase (the gain
grows with the number of steps, not with dt). Per configuration and row option it reports the
spectral radius, the eigenvalues above 1.001, the largest singular value in the mass norm, the
particles whose own 2x2 block amplifies, and the kinetic-energy ratio |A u*|^2 / |u*|^2 of the
step's actual u*.

    python bench/projection_spectrum.py        # 20x40, dt* 0.004, steps 300 1500 1700 1900 (~5 min)
    python bench/projection_spectrum.py --run-surface-mls linear   # configurations of that run
    python bench/projection_spectrum.py --quick   # 10x20, two steps (~1 min)
    python bench/projection_spectrum.py --run-surface-mls linear --dt-star 0.002 \
        --steps 950 1050 1150 --run-args '--r-factor 1.0 --gamma 0'   # any run's configurations

Row options compared on each configuration: quadratic MLS in every inner row ('same'),
linear MLS in the inner rows within 2h of the free surface ('linear') and the same with their
pressure part scaled to their source (--row-bias corrected: 'linear corrected'). Writes
bench/results/projection_spectrum{_quick,_<n>x<2n>}{_run_linear}{_dt<dt*>}{_<run args>}.{json,md}.
"""
import dataclasses
import shlex
import tempfile
import time

import numpy as np

from harness import arg_parser, md_table, write_results

H = 0.6
ROWS = ("same", "linear", "linear corrected")
ROW_NAMES = {"same": "quadratic", "linear": "linear", "linear corrected": "linear, corrected"}


def projection_map(step, option):
    """(A, fluid indices, row system) of the step held at the correction: A maps the fluid's
    u* (2 per particle, x then y) to u^{n+1} with the given choice of the near-surface rows
    (one of ROWS)."""
    surface_linear = option != "same"
    from isph_petsc.kernels.gradients import corrected_gradient
    from isph_petsc.particles import DUMMY
    from isph_petsc.pressure_system import assemble_pressure_system
    from isph_petsc.stages.projection import source_gamma, source_velocity
    particles, state, arrays, scene = step.particles, step.state, step.arrays, step.scene
    stepper = step.stepper
    numerics = dataclasses.replace(scene.numerics, surface_linear=surface_linear,
                                   row_bias="corrected" if option == "linear corrected"
                                   else "raw")
    low = arrays["near"] if surface_linear else None
    gamma = source_gamma(scene)
    n = len(particles)
    fl = np.flatnonzero(state.fluid)
    nf = fl.size
    wall_vel = arrays["wall_vel"]
    u_walls = arrays["ustar"].copy()
    u_walls[fl] = 0.0

    def system(u):
        return assemble_pressure_system(particles, state.nbr, numerics, scene.dx, scene.rho0,
                                        source_velocity(step, u), wall_vel, arrays["rho_src"],
                                        step.dt, gamma=gamma, low_order=low)
    base = system(u_walls)
    nr = base.rhs.size
    matrix = np.zeros((nr, nr))       # dense: a few thousand rows at the study's sizes
    np.add.at(matrix, (np.repeat(np.arange(nr), np.diff(base.indptr)), base.cols), base.vals)
    rhs = np.zeros((nr, 2 * nf))
    dummy_value = np.zeros((n, 2 * nf))
    for k in range(2 * nf):
        u = u_walls.copy()
        u[fl[k // 2], k % 2] += 1.0
        s = system(u)
        rhs[:, k] = s.rhs - base.rhs
        dummy_value[:, k] = s.dummy_value - base.dummy_value
    p = np.zeros((n, 2 * nf))
    p[base.row_particle] = np.linalg.solve(matrix, rhs)
    dummies = np.flatnonzero(particles.kind[: particles.n_owned] == DUMMY)
    p[dummies] = p[particles.parent[dummies]] + dummy_value[dummies]
    a = np.eye(2 * nf)
    grad = np.zeros((n, 2))
    unused = np.zeros(1, np.int64)
    for k in range(2 * nf):
        grad[:] = 0.0
        corrected_gradient(particles.x, particles.vol, p[:, k], state.fluid, state.nbr[0],
                           state.nbr[1], stepper.h, stepper.kernel, grad, unused,
                           particles.n_owned)
        a[:, k] -= (step.dt / scene.rho0) * grad[fl].ravel()
    return a, fl, base


def figures(step, a, fl, base):
    """The map's figures (see the module docstring)."""
    from isph_petsc.kernels import rankine
    particles, arrays, scene = step.particles, step.arrays, step.scene
    mass = np.repeat(particles.vol[fl] * scene.rho0, 2)
    root = np.sqrt(mass)
    eig = np.linalg.eigvals(a)
    sigma = np.linalg.svd(root[:, None] * a / root[None, :], compute_uv=False)
    blocks = np.array([np.abs(np.linalg.eigvals(a[2 * i:2 * i + 2, 2 * i:2 * i + 2])).max()
                       for i in range(fl.size)])
    grow = blocks > 1.001
    near = arrays["near"][fl]
    ustar = arrays["ustar"][fl].ravel()
    ke = np.sum(mass * ustar ** 2)
    inner = base.row_type[fl] == rankine.INNER
    return {"spectral_radius": float(np.abs(eig).max()),
            # every u* the source does not see (B u* = 0) passes unchanged: at least
            # 2 n_fluid - n_rows eigenvalues are exactly 1 (a check of the map itself)
            "eigenvalues_at_1": int(np.sum(np.abs(eig - 1.0) < 1e-8)),
            "n_rows": int(base.rhs.size),
            "eigenvalues_above_1.001": int(np.sum(np.abs(eig) > 1.001)),
            "sigma_max": float(sigma[0]),
            "growing_blocks": int(grow.sum()),
            "growing_blocks_near_surface": int((grow & near).sum()),
            "growing_blocks_inner_rows": int((grow & inner).sum()),
            "largest_block": float(blocks.max()),
            "ke_ratio": float(np.sum(mass * (a @ ustar) ** 2) / ke) if ke > 0 else None}


def main():
    ap = arg_parser(__doc__, quick="10x20, two steps")
    ap.add_argument("--n", type=int, default=None,
                    help="particles over the column height (default 20: 20x40)")
    ap.add_argument("--dt-star", type=float, default=0.004)
    ap.add_argument("--steps", type=int, nargs="+", default=None,
                    help="the steps to hold (default 300 1500 1700 1900; quick: 100 300)")
    ap.add_argument("--run-surface-mls", choices=("same", "linear"), default=None,
                    help="the near-surface rows of the run that makes the configurations "
                         "(default: the code's default)")
    ap.add_argument("--run-args", default="",
                    help="further options of the run that makes the configurations, as one "
                         "string (e.g. '--r-factor 1.0 --gamma 0'); the maps use the run's own "
                         "numerics")
    a = ap.parse_args()
    from isph_petsc import cli
    from isph_petsc.stages import projection
    n = a.n or (10 if a.quick else 20)
    steps = a.steps or ([100, 300] if a.quick else [300, 1500, 1700, 1900])
    rows = []
    original = projection.Correct.run

    def held(self, step):
        if step.number in steps:
            for option in ROWS:
                t0 = time.perf_counter()
                amap, fl, base = projection_map(step, option)
                rows.append({"step": step.number,
                             "t_star": step.time / (H / 9.81) ** 0.5, "fluid": int(fl.size),
                             "rows": option, **figures(step, amap, fl, base),
                             "seconds": time.perf_counter() - t0})
                print(rows[-1], flush=True)
        return original(self, step)
    projection.Correct.run = held
    args = ["run", "dam_break", "--preset", "b", "--dx", repr(H / n), "--dt-star",
            repr(a.dt_star), "--t-end", repr((max(steps) + 1) * a.dt_star * (H / 9.81) ** 0.5),
            "--quiet"]
    if a.run_surface_mls:
        args += ["--surface-mls", a.run_surface_mls]
    extra = shlex.split(a.run_args)
    args += extra
    try:
        with tempfile.TemporaryDirectory() as work:
            code = cli.main(args + ["--output", f"{work}/run.h5"])
    finally:
        projection.Correct.run = original
    if code not in (0, None):
        raise SystemExit(f"projection_spectrum: the run failed (exit {code})")
    md = (f"Dam break b at {n}x{2 * n}, dt* {a.dt_star}, the run's near-surface rows: "
          f"{a.run_surface_mls or 'the default'}"
          + (f", further options: `{a.run_args}`" if extra else "")
          + f", steps {' '.join(map(str, steps))}. The projection's map u* -> u^(n+1) held at "
          "each step, for each choice of the near-surface rows (an exact projection: spectral "
          "radius 1, sigma_max 1, no growing block, ke ratio <= 1)\n\n"
          + md_table(["step", "t*", "rows near the surface", "spectral radius", "eigenvalues > "
                      "1.001", "sigma_max (mass norm)", "growing 2x2 blocks (near surface)",
                      "largest block", "ke ratio of u*"],
                     [[r["step"], f"{r['t_star']:.2f}", ROW_NAMES[r["rows"]],
                       f"{r['spectral_radius']:.4f}",
                       r["eigenvalues_above_1.001"], f"{r['sigma_max']:.3f}",
                       f"{r['growing_blocks']} ({r['growing_blocks_near_surface']})",
                       f"{r['largest_block']:.4f}", f"{r['ke_ratio']:.5f}"] for r in rows]))
    parts = (["projection_spectrum"] + (["quick"] if a.quick else
                                         [f"{n}x{2 * n}"] if n != 20 else [])
             + ([f"run_{a.run_surface_mls}"] if a.run_surface_mls else [])
             + ([f"dt{a.dt_star:g}".replace(".", "")] if a.dt_star != 0.004 else [])
             + (["".join(t.lstrip("-").replace("-", "").replace(".", "") for t in extra)]
                if extra else []))
    write_results(a.out, "_".join(parts), {"rows": rows, "n": n, "dt_star": a.dt_star,
                                           "run_surface_mls": a.run_surface_mls,
                                           "run_args": extra, "steps": steps}, md)


if __name__ == "__main__":
    main()
