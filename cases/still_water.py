"""Still water in a tank: the seed's Section 5 hydrostatic test (Zheng et al. 2017).

Tank 1.0 m long, water depth 0.5 m; Ny particles over the depth (dx = h/Ny): wall row at y = 0,
fluid rows at y = dx .. h, the top row (y = h) is the free surface (p = 0), Neumann on the walls.
The analytic pressure is p = rho g (h - y). The probe is the seed's Table 4 point: the fluid
particle at x = 0.5 m one spacing above the bottom (p/(rho g) = h - dx exactly). A --length that
is not a whole number of spacings is built as the nearest whole number (geometry.lattice_fill,
with a warning; info length is the length built, length_requested the one given).

Two robustness variants (bench/stress.py):
* --closed true: a roof wall row one spacing above the top fluid row, so the tank is sealed and
  full. No particle is on a free surface: every row is Neumann or inner, the pressure is fixed
  only up to a constant, and the assembly pins one particle (isph_r_method.md 4). The analytic
  field is then rho g (h - y) plus a constant; the metrics compare with the mean removed.
* --droplet X,Y: one extra fluid particle at rest at (X, Y) above the water, more than a kernel
  support from everything: a particle with no neighbours. Its block of the matrix is a single
  row; it must fall freely, y(t) = Y - g t^2 / 2 (probes droplet_x, droplet_y), until it meets
  the water. The side walls are raised above it.
"""
import functools
import math
import re

import numpy as np

from isph_petsc.config import ConfigError, Param
from isph_petsc.geometry import assemble_scene_particles, fluid_block, lattice_fill, rectangular_tank
from isph_petsc.particles import FLUID
from isph_petsc.scene import Scene, scene_settings
from isph_petsc.validation import still_water as validation

NAME = "still_water"
DESCRIPTION = "hydrostatic tank, seed Sec. 5: p = rho g (h - y), checks the pressure solver"
# the common parameters whose default this case chooses (config.case_parameters): the seed's
# fixed top row as the free surface
DEFAULTS = {"free_surface": "fixed"}
PARAMS = (
    Param("ny", int, 50, "particles over the depth (the seed's Ny); dx = depth/ny", minimum=2,
          min_inclusive=True, maximum=2000),
    Param("length", float, 1.0, "tank length [m]", minimum=0.0, unit=" m"),
    Param("depth", float, 0.5, "water depth h [m]", minimum=0.0, unit=" m"),
    Param("jitter", float, 0.0, "random displacement of fluid particles, fraction of dx",
          minimum=0.0, maximum=0.3, min_inclusive=True),
    Param("seed", int, 1, "random seed for --jitter", minimum=0, min_inclusive=True),
    Param("closed", bool, False, "sealed full tank: a roof one spacing above the top fluid row, "
          "no free surface (pressure fixed up to a constant)"),
    Param("droplet", str, None, "an extra particle at rest at X,Y [m] above the water, with no "
          "neighbours (falls freely)"),
    Param("rho0", float, 1000.0, "density [kg/m^3]", minimum=0.0),
    Param("g", float, 9.81, "gravity [m/s^2]", minimum=0.0),
)


def build(params, numerics):
    """The tank of still water: the fluid lattice (jittered with --jitter) whose top row is the
    free surface (none with --closed), the tank walls (a roof with --closed) with three dummy
    layers, the droplet if any, the probe p_probe (the seed's Table 4 particle) and, with a
    droplet, droplet_x and droplet_y [m], and the metrics (validation.still_water.metrics).
    Reads ny, length [m], depth [m], jitter, seed, closed, droplet, dx, rho0 [kg/m^3],
    g [m/s^2] and t_end [s]; numerics: the run's pressure_system.Numerics. Returns the Scene."""
    h, L_requested = params["depth"], params["length"]
    dx = h / params["ny"]
    if params["dx"] is not None:
        if abs(params["dx"] - dx) > 1e-9 * dx:
            raise ConfigError(f"--dx {params['dx']:g} contradicts --ny {params['ny']} (depth "
                              f"{h:g} m gives dx = {dx:g} m); give one of them")
    # the tank is the nearest whole number of spacings long (the fluid fills it on the dx
    # lattice); L is the length really built (the requested one when whole), for the walls,
    # the probe at L/2 and the droplet's bounds
    fill = lattice_fill(L_requested, dx, "--length", "the tank is {} m long", unit="spacings")
    L = fill.length
    nx = fill.count - 1
    if nx < 2:
        raise ConfigError(f"--length {L_requested:g} m holds fewer than 2 fluid columns at dx = "
                          f"{dx:g} m ({nx}); use --length >= {3 * dx:g}")
    rho0, g = params["rho0"], params["g"]
    closed = params["closed"]
    fluid, top = fluid_block(dx, dx, nx, params["ny"], dx, rho0, jitter=params["jitter"],
                             rng=np.random.default_rng(params["seed"]), keep_top_row_height=True)
    fluid.free_surface[:] = top & (not closed)   # the seed's definition: p = 0 on the top row
    wall_top = h + dx if closed else h
    parts = [fluid]
    drop = None
    if params["droplet"] is not None:
        if closed:
            raise ConfigError("--droplet needs a free surface to fall to: drop --closed true")
        drop = _parse_droplet(params["droplet"], L, h, dx, numerics)
        one, _ = fluid_block(drop[0], drop[1], 1, 1, dx, rho0)
        parts.append(one)
        # side walls raised to the first whole spacing at least 2 dx above the droplet
        wall_top = math.ceil((drop[1] + 2.0 * dx) / dx - 1e-9) * dx
    tank = rectangular_tank(L, wall_top, dx, n_dummy=3, rho0=rho0, closed=closed)
    particles = assemble_scene_particles(parts + [tank])
    drop_gid = int(nx * params["ny"]) if drop is not None else None

    def probe_index(particles):
        """The fluid particle nearest to (L/2, dx): the seed's Table 4 point."""
        fluid = np.flatnonzero(particles.kind == FLUID)
        distance2 = (particles.x[fluid, 0] - 0.5 * L) ** 2 + (particles.x[fluid, 1] - dx) ** 2
        return fluid[np.argmin(distance2)]

    probes = {"p_probe": lambda context: float(
        context.particles.p[probe_index(context.particles)])}
    if drop is not None:
        def droplet(axis):
            def probe(context):     # collective: the owner's value, -inf elsewhere, maxed
                particles = context.particles
                k = np.flatnonzero((particles.gid == drop_gid) & context.owned)
                return float(context.decomp.allmax(float(particles.x[k[0], axis]) if k.size
                                                   else -math.inf))
            return probe
        probes.update(droplet_x=droplet(0), droplet_y=droplet(1))
    info = {"depth": h, "length": L, "length_requested": L_requested, "closed": closed,
            "analytic": "p = rho0 g (depth - y)" + (" + const" if closed else "")}
    if drop is not None:
        info.update(droplet=list(drop), droplet_gid=drop_gid)
    metrics = functools.partial(validation.metrics, probe_index=probe_index, depth=h, rho0=rho0,
                                g=g, closed=closed, droplet_gid=drop_gid)
    return Scene(particles=particles, dx=dx, numerics=numerics, rho0=rho0, gravity=(0.0, -g),
                 t_end=params["t_end"] or 0.0, metrics=metrics, **scene_settings(params),
                 time_scale=float(np.sqrt(h / g)), probes=probes, info=info,
                 warnings=[fill.warning] if fill.warning else [])


def _parse_droplet(text, L, h, dx, numerics):
    match = re.fullmatch(r"\s*([^,]+),([^,]+)\s*", text)
    try:
        x, y = float(match.group(1)), float(match.group(2))
    except (AttributeError, ValueError):
        raise ConfigError(f"--droplet {text!r}: expected X,Y in metres, e.g. "
                          f"--droplet {L / 2:g},{h + 10 * dx:g}") from None
    if not (np.isfinite(x) and np.isfinite(y)):
        raise ConfigError(f"--droplet {text!r}: X and Y must be finite numbers")
    gap = 2.0 * numerics.h(dx)         # the kernel support
    if not (gap < x < L - gap):
        raise ConfigError(f"--droplet {text!r}: X = {x:g} m must be more than a kernel support "
                          f"({gap:g} m) from the side walls, inside (0, {L:g}) m")
    if y > h + 2.0 * L:
        raise ConfigError(f"--droplet {text!r}: Y = {y:g} m is more than twice the tank length "
                          f"above the water (the side walls are raised above the droplet); "
                          f"give Y up to {h + 2.0 * L:g} m")
    if y <= h + gap:
        raise ConfigError(f"--droplet {text!r}: Y = {y:g} m must be more than a kernel support "
                          f"({gap:g} m) above the water surface at {h:g} m, so it has no "
                          f"neighbours; e.g. Y = {h + 10 * dx:g}")
    return x, y
