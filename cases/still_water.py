"""Still water in a tank: the seed's Section 5 hydrostatic test (Zheng et al. 2017).

Tank 1.0 m long, water depth 0.5 m; Ny particles over the depth (dx = h/Ny): wall row at y = 0,
fluid rows at y = dx .. h, the top row (y = h) is the free surface (p = 0), Neumann on the walls.
The analytic pressure is p = rho g (h - y). The probe is the seed's Table 4 point: the fluid
particle at x = 0.5 m one spacing above the bottom (p/(rho g) = h - dx exactly).
"""
import numpy as np

from isph_petsc.config import ConfigError, Param
from isph_petsc.geometry import assemble_scene_particles, fluid_block, lattice_count, rectangular_tank
from isph_petsc.particles import FLUID
from isph_petsc.scene import Scene

NAME = "still_water"
DESCRIPTION = "hydrostatic tank, seed Sec. 5: p = rho g (h - y), checks the pressure solver"
PARAMS = (
    Param("ny", int, 50, "particles over the depth (the seed's Ny); dx = depth/ny", minimum=2,
          min_inclusive=True, maximum=2000),
    Param("length", float, 1.0, "tank length [m]", minimum=0.0, unit=" m"),
    Param("depth", float, 0.5, "water depth h [m]", minimum=0.0, unit=" m"),
    Param("jitter", float, 0.0, "random displacement of fluid particles, fraction of dx",
          minimum=0.0, maximum=0.3, min_inclusive=True),
    Param("seed", int, 1, "random seed for --jitter", minimum=0, min_inclusive=True),
    Param("rho0", float, 1000.0, "density [kg/m^3]", minimum=0.0),
    Param("g", float, 9.81, "gravity [m/s^2]", minimum=0.0),
)


def build(prm, numerics):
    h, L = prm["depth"], prm["length"]
    dx = h / prm["ny"]
    if prm["dx"] is not None:
        if abs(prm["dx"] - dx) > 1e-9 * dx:
            raise ConfigError(f"--dx {prm['dx']:g} contradicts --ny {prm['ny']} (depth {h:g} m "
                              f"gives dx = {dx:g} m); give one of them")
    nx = lattice_count(L, dx, "--length") - 1
    if nx < 2:
        raise ConfigError(f"--length {L:g} m holds fewer than 2 fluid columns at dx = {dx:g} m")
    rho0, g = prm["rho0"], prm["g"]
    fluid, top = fluid_block(dx, dx, nx, prm["ny"], dx, rho0, jitter=prm["jitter"],
                             rng=np.random.default_rng(prm["seed"]), keep_top_row_height=True)
    fluid.free_surface[:] = top      # the seed's definition: p = 0 on the top row
    tank = rectangular_tank(L, h, dx, n_dummy=3, rho0=rho0)
    ps = assemble_scene_particles([fluid, tank])

    def p_exact(x):
        return rho0 * g * (h - x[:, 1])

    def probe_index(ps):
        f = np.flatnonzero(ps.kind == FLUID)
        # the fluid particle nearest to (L/2, dx): the seed's Table 4 point
        d = (ps.x[f, 0] - 0.5 * L) ** 2 + (ps.x[f, 1] - dx) ** 2
        return f[np.argmin(d)]

    def metrics(ps, history=None):
        f = ps.kind == FLUID
        i = probe_index(ps)
        err = np.abs(ps.p[f] - p_exact(ps.x[f]))
        return {"p_probe_over_rho_g": float(ps.p[i] / (rho0 * g)),
                "p_probe_exact_over_rho_g": float(h - ps.x[i, 1]),
                "probe_position": [float(ps.x[i, 0]), float(ps.x[i, 1])],
                "p_error_max_rel": float(err.max() / (rho0 * g * h)),
                "p_error_rms_rel": float(np.sqrt(np.mean(err ** 2)) / (rho0 * g * h))}

    return Scene(particles=ps, dx=dx, numerics=numerics, rho0=rho0, gravity=(0.0, -g), nu=0.0,
                 t_end=prm["t_end"] or 0.0, metrics=metrics, free_surface="fixed",
                 time_scale=float(np.sqrt(h / g)),
                 probes={"p_probe": lambda ctx: float(ctx.ps.p[probe_index(ctx.ps)])},
                 info={"depth": h, "length": L, "analytic": "p = rho0 g (depth - y)"})
