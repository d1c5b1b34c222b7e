"""Sloshing in a swaying tank. The tank is swayed as X = a0 (1 - cos(2 pi t/T0)) e from rest.

Presets (any of --ny --length --height --depth --a0 --period --t-end overrides the preset's):
  seed       violent sloshing (Zheng et al. 2017, Sec. 6.2; isph_r_method.md 6): tank
             l = 0.6 m long and 0.3 m high, fill d = 0.12 m, a0 = 0.05 m, T0 = 1.5 s (the first
             linear mode is T1 = 1.17 s), e = +x, t_end 7 s. Particles: --ny over the depth (the
             seed's 20x100 ... 50x250 are --ny 20 ... 50, default 20). p1 on the left wall at
             h1/l = 0.1667 (0.1 m above the bed). Closed (a roof row with its dummies): with
             the seed's a0 the run-up reaches the roof.
  faltinsen  Faltinsen, Rognebakke, Lukovsky & Timokha (2000), the measured elevation
             0.05 m from the left wall (../shared/data/faltinsen2000_sloshing_elevation.csv):
             tank 1.73 m long, depth 0.6 m, a0 = 0.032 m, T0 = 1.3 s (above the first mode,
             T1 = 1.67 s), e = -x, so the tank acceleration is -a0 (2 pi/T0)^2 cos(2 pi t/T0),
             the data file's forcing, and the left-wall elevation first falls, as in the data.
             t_end 10 s (the record spans 0.10 ... 9.89 s). --ny 26 by default (dx = 0.0231 m;
             1.73 m is then 74.97 spacings, 52 gives 149.93). Side walls 1.0 m high, open: the
             recorded run-up (eta <= 0.142 m) stays 0.26 m below their top, so a roof would
             only add particles. p1 on the left wall 0.1 m above the bed (the seed's sensor
             height in metres). Gauge eta (probes.WaveGauge) 0.05 m from the left wall, above
             the still level d + dx/2 (the top of the still lattice's cells); metrics against
             the record up to the first particle lost (validation.sloshing.faltinsen_comparison).
When the tank length is not a whole number of spacings the wall rows take the nearest whole
number (geometry.rectangular_tank, exact=False) and the fluid columns are centred between the
walls (gaps within dx/4 of dx). With --dx (and no --ny) a fill depth that is not a whole number
of spacings gets the nearest whole number of rows (geometry.lattice_fill, with a warning): info
depth is the depth filled, depth_requested the one given.

--frame inertial (default): the tank's walls and dummies move with the sway law and carry its
velocity into the Neumann condition; p1 and eta move with the tank. --frame tank: fixed walls
and the body force -A(t) added to gravity. The two give the same pressure up to the
numerical error (compared by bench/moving_boundaries_study.py; not a test tolerance).
"""
import functools
import math

from isph_petsc.boundaries import WallGroup
from isph_petsc.config import ConfigError, Param, n_theta_for_centre
from isph_petsc.geometry import assemble_scene_particles, fluid_block, lattice_fill, rectangular_tank
from isph_petsc.motion import Sway
from isph_petsc.particles import FLUID
from isph_petsc.probes import FluidVolume, MovingWallPressure, WallPressure, WaveGauge
from isph_petsc.scene import Scene, scene_settings
from isph_petsc.validation import sloshing as validation

NAME = "sloshing"
DESCRIPTION = ("swaying tank: preset seed (Sec. 6.2, l = 0.6 m, fill 0.12 m, a0 = 0.05 m, "
               "T0 = 1.5 s) or faltinsen (1.73 m, 0.6 m, 0.032 m, 1.3 s; elevation vs data)")
PRESETS = {
    "seed": {"ny": 20, "length": 0.6, "height": 0.3, "depth": 0.12, "a0": 0.05, "period": 1.5,
             "direction": (1.0, 0.0), "closed": True, "t_end": 7.0},
    "faltinsen": {"ny": 26, "length": 1.73, "height": 1.0, "depth": 0.6, "a0": 0.032,
                  "period": 1.3, "direction": (-1.0, 0.0), "closed": False, "t_end": 10.0},
}
PRESET_KEYS = ("ny", "length", "height", "depth", "a0", "period")
PARAMS = (
    Param("preset", str, "seed", "seed (violent, Sec. 6.2) or faltinsen (Faltinsen et al. 2000, "
          "elevation record)", choices=tuple(PRESETS)),
    Param("ny", int, None, "particles over the fill depth (default: the preset's; the seed's "
          "20 ... 50)", minimum=4, min_inclusive=True, maximum=500),
    Param("length", float, None, "tank length l [m] (default: the preset's)", minimum=0.0,
          unit=" m"),
    Param("height", float, None, "tank height [m] (default: the preset's)", minimum=0.0, unit=" m"),
    Param("depth", float, None, "fill depth d [m] (default: the preset's)", minimum=0.0, unit=" m"),
    Param("a0", float, None, "sway amplitude [m] (default: the preset's)", minimum=0.0,
          min_inclusive=True, unit=" m"),
    Param("period", float, None, "sway period T0 [s] (default: the preset's)", minimum=0.0,
          unit=" s"),
    Param("frame", str, "inertial", "moving walls (inertial) or fixed walls with a body force "
          "(tank)", choices=("inertial", "tank")),
    Param("dt_star", float, None, "fixed dt sqrt(g/d) (default: the seed's 0.008 at the preset's "
          "--ny, scaled by preset ny / ny above it: a constant Courant number)", minimum=0.0),
    Param("rho0", float, 1000.0, "density [kg/m^3]", minimum=0.0),
    Param("g", float, 9.81, "gravity [m/s^2]", minimum=0.0),
)
# the seed's dt sqrt(g/d) at the preset's resolution; finer runs scale it with dx (a constant
# Courant number). Measured, seed preset: with 0.008 at every resolution the run at ny 50
# (Courant ~1 in the run-up jets) broke up from t = 1.9 s (u_max 22 m/s, 4,200 of 12,500
# particles free by 3 s) while ny 20 ran the 7 s; ny 30 with 0.008 * 20/30 ran cleanly
DT_STAR = 0.008
# the common parameters whose default this case chooses (config.case_parameters). Measured
# (docs/design_findings.md): with the MLS centre a 42 kPa single-row spike at 0.85 s (seed,
# ny 20); with quadratic MLS in the rows next to the free surface a checkerboard pressure mode
# under the crowded surface near the walls (Faltinsen, ny 26: first spike 0.81 s, blow-up
# 1.9 s); nodal centre + linear surface rows (the common default since the tenth pass) run
# the record
DEFAULTS = {"centre": "nodal", "n_theta": n_theta_for_centre,
            "gamma": 0.05, "shifting": 2.0, "nu": 1e-6}
PROBE_HEIGHT = 0.1667        # seed: p1 at h1 / l on the left wall
P1_FALTINSEN = 0.1           # faltinsen: p1 on the left wall, m above the bed
GAUGE_X = 0.05               # faltinsen: the record's gauge, m from the left wall


def build(params, numerics):
    """The swaying tank of preset --preset: fluid block, tank walls (closed for seed) with three
    dummy layers, the sway law, probes p1 (and the gauge eta for faltinsen) and the fluid
    volume, and the metrics (validation.sloshing.metrics). Reads preset, ny or dx, length,
    height, depth [m], a0 [m], period [s] (each defaulting to the preset's), frame, dt_star,
    rho0 [kg/m^3], g [m/s^2], t_end [s] and the run settings (scene_settings); numerics: the
    run's pressure_system.Numerics. Returns the Scene."""
    preset = PRESETS[params["preset"]]
    values = {k: params[k] if params[k] is not None else preset[k] for k in PRESET_KEYS}
    L, H, d_requested = values["length"], values["height"], values["depth"]
    ny, d, dx, fill = _fill_resolution(params, values["ny"], d_requested)
    if d >= H:
        raise ConfigError(f"--depth {d_requested:g} m must be below the tank --height {H:g} m"
                          + (f" (filled {d:g} m with dx = {dx:g} m)" if d != d_requested
                             else ""))
    nx, x0 = _fluid_columns(L, dx)
    rho0, g = params["rho0"], params["g"]
    fluid, _ = fluid_block(x0, dx, nx, ny, dx, rho0)
    tank = rectangular_tank(L, H, dx, n_dummy=3, rho0=rho0, exact=False, closed=preset["closed"])
    particles = assemble_scene_particles([fluid, tank])
    law = Sway(values["a0"], values["period"], preset["direction"])
    faltinsen = params["preset"] == "faltinsen"
    y1 = P1_FALTINSEN if faltinsen else PROBE_HEIGHT * L
    y_still = d + 0.5 * dx                   # the top of the still lattice's cells
    time_scale = math.sqrt(d / g)
    t_end = params["t_end"] if params["t_end"] is not None else preset["t_end"]
    info = {"preset": params["preset"], "length": L, "height": H, "depth": d,
            "depth_requested": d_requested, "a0": values["a0"],
            "period": values["period"], "direction": list(preset["direction"]),
            "closed": preset["closed"], "frame": params["frame"], "ny": ny, "nx": nx,
            "fluid_x0": x0, "probe_p1": [0.0, y1]}
    if faltinsen:
        info.update({"probe_eta": [GAUGE_X, y_still], "still_level": y_still})
    walls, body_force, probes, domain = _frame_setup(params["frame"], particles, law,
                                                     values["a0"], L, H, dx, y1,
                                                     y_still if faltinsen else None)
    metrics = functools.partial(
        validation.metrics, preset=params["preset"], length=L, depth=d, a0=values["a0"],
        period=values["period"], direction_x=preset["direction"][0],
        gauge_x=GAUGE_X if faltinsen else None, rho0=rho0, g=g)
    fixed_dt = (params["dt_star"] if params["dt_star"] is not None
                else DT_STAR * min(1.0, preset["ny"] / ny)) * time_scale
    return Scene(particles=particles, dx=dx, numerics=numerics, rho0=rho0, gravity=(0.0, -g),
                 t_end=t_end, time_scale=time_scale, fixed_dt=fixed_dt,
                 **scene_settings(params),
                 snapshot_every=t_end / 70.0 if t_end > 0 else None, info=info,
                 wall_groups=walls, body_force=body_force, domain=domain, probes=probes,
                 metrics=metrics, warnings=[fill.warning] if fill is not None and fill.warning
                 else [])


def _fill_resolution(params, ny, d_requested):
    """(ny, depth filled d [m], dx [m], the lattice_fill or None) of the fill: ny rows over
    the requested depth d_requested [m] (dx = d / ny), or with --dx (and no --ny) the nearest
    whole number of rows of that spacing. Raises ConfigError for fewer than 4 rows or a --dx
    that contradicts --ny."""
    fill = None
    if params["ny"] is None and params["dx"] is not None:
        # --dx: the depth holds the nearest whole number of rows; d is the depth really filled,
        # and the still level, the time scale and p / (rho g d) use it (the fluid that is
        # there). A whole depth keeps dx = d / ny, as with --ny (runs unchanged bit for bit)
        fill = lattice_fill(d_requested, params["dx"], "--depth", "the fill is {} m deep",
                            unit="rows of particles")
        ny, d = fill.count, fill.length
        dx = params["dx"] if fill.warning else d / ny
        if ny < 4:
            raise ConfigError(f"--dx {params['dx']:g} m leaves fewer than 4 particles over the "
                              f"fill depth ({ny} over --depth {d_requested:g} m); use --dx <= "
                              f"{d_requested / 4:g} or give --ny")
    else:
        d = d_requested
        dx = d / ny
        if params["dx"] is not None and abs(params["dx"] - dx) > 1e-9 * dx:
            raise ConfigError(f"--dx {params['dx']:g} contradicts --ny {ny} (depth {d:g} m "
                              f"gives dx = {dx:g} m); give one of them")
    return ny, d, dx, fill


def _fluid_columns(L, dx):
    """(number of fluid columns nx, x of the first column [m]) of a tank L [m] long: the
    columns centred between the walls, at x = dx, 2 dx, ... when L is a whole number of
    spacings dx [m], else the nearest whole number with the gaps shared equally."""
    nx = int(round(L / dx)) - 1
    if nx < 2:
        raise ConfigError(f"--length {L:g} m holds fewer than 3 spacings dx = {dx:g} m")
    whole = abs(L / dx - (nx + 1)) <= 1e-6 * (nx + 1)
    x0 = dx if whole else 0.5 * (L - (nx - 1) * dx)
    return nx, x0


def _frame_setup(frame, particles, law, a0, L, H, dx, y1, y_gauge):
    """(wall groups, body force, probes, domain) of the --frame: inertial, the whole tank a
    wall group moving with the sway ``law`` and the probes moving with it, the domain the box
    the swaying tank sweeps; tank, fixed walls, the body force -A(t) and fixed probes. p1 on
    the left wall y1 [m] above the bed, the gauge eta GAUGE_X from the left wall on still water
    at y_gauge [m] (None: no gauge), the fluid volume; a0 [m], L, H, dx [m]."""
    if frame == "inertial":
        walls = (WallGroup(particles.kind != FLUID, law, "tank"),)   # the whole tank, rigidly
        body_force = None
        probes = {"p1": MovingWallPressure(0.0, y1, law)}
        if y_gauge is not None:
            probes["eta"] = WaveGauge(GAUGE_X, y_gauge, law)
        # the box the swaying tank sweeps: a particle leaving it went through a wall (removed)
        swept = 2.0 * abs(a0) * law.e[0]
        domain = (min(0.0, swept) - 4 * dx, L + max(0.0, swept) + 4 * dx, -4 * dx, 10 * H)
    else:
        walls = ()
        body_force = functools.partial(_frame_force, law)
        probes = {"p1": WallPressure(0.0, y1)}
        if y_gauge is not None:
            probes["eta"] = WaveGauge(GAUGE_X, y_gauge)
        domain = (-4 * dx, L + 4 * dx, -4 * dx, 10 * H)
    probes["volume"] = FluidVolume()
    return walls, body_force, probes, domain


def _frame_force(law, t):
    """The tank frame's body force per unit mass -A(t) [m/s^2] of the sway law."""
    return tuple(-law.state(t)[2])
