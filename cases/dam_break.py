"""Dam break: a water column l wide and h high at the left end of a tank w long (Zheng et al.
2017, Sec. 6.1), released at t = 0 from hydrostatic rest.

Presets (the seed's two cases; any of --l --h --w overrides the preset's value):
  a  l/h = 0.5, w/h = 4.5: the surge front on the dry bed against Martin & Moyce (1952),
     column a = l = 2.25 in, Z = front/l against T = t sqrt(2g/l)
  b  l/h = 2, w/h = 5.366: pressure on the right wall at h1/h = 0.1833 against Buchner (2002)
     / Zhou et al. (1999), H = h = 0.6 m, p/(rho g h) against t sqrt(g/h)
Resolution: dx (default min(l, h)/40, the seed's 40x80); the seed's 60x120, 80x160 and
100x200 are dx = min(l, h)/60, /80, /100. A column width or height that is not a whole number
of spacings is filled with the nearest whole number (geometry.lattice_fill, with a warning):
info l and h are the sizes filled, l_requested and h_requested the ones given, and the probe
height and the scales use the filled sizes. Probes: p1 (the seed's sensor, right wall at
0.1833 h), front (/probes/front, from the left wall, spray excluded), column_height (residual
column at the left wall), volume; ``--probe NAME=X,Y`` adds wall-pressure sensors.
"""
import functools
import math
import re

from isph_petsc.config import ConfigError, Param, n_theta_for_centre
from isph_petsc.geometry import assemble_scene_particles, fluid_block, lattice_fill, rectangular_tank
from isph_petsc.probes import ColumnHeight, FluidVolume, SurgeFront, WallPressure
from isph_petsc.scene import Scene, scene_settings
from isph_petsc.validation import dam_break as validation

NAME = "dam_break"
DESCRIPTION = ("collapsing water column (seed Sec. 6.1): preset a surge front vs Martin & Moyce, "
               "preset b right-wall pressure vs Buchner/Zhou")
PRESETS = {
    "a": {"l": 0.05715, "h": 0.1143, "w": 4.5 * 0.1143, "tank_height": 2.0 * 0.1143,
          "t_star_end": 1.75},      # T = t sqrt(2g/l) = 3.5
    "b": {"l": 1.2, "h": 0.6, "w": 5.366 * 0.6, "tank_height": 3.0 * 0.6, "t_star_end": 8.0},
}
PROBE_HEIGHT = 0.1833        # the seed's sensor: right wall, h1/h
DT_STAR = 0.008              # the seed's fixed dt sqrt(g/h), the measured robust default
# the common parameters whose default this case chooses (config.case_parameters):
DEFAULTS = {
    # measured: with the MLS centre the line-pattern pressure mode of the stretched toe grows
    # (blow-up at t sqrt(g/h) ~ 0.7 in preset b, 40x80); the nodal centre keeps the rows'
    # diagonal (docs/design_findings.md)
    "centre": "nodal",
    "n_theta": n_theta_for_centre,
    # density-term weight: measured best of 0 / 0.01 / 0.05 / 0.1 (40x80,
    # bench/results/dam_break_sweep.md): p1 noise 0.16 against 0.35
    "gamma": 0.05,
    "shifting": 2.0,         # Lind et al. A: without shifting the toe clumps (rho* error 12 %)
    "nu": 1e-6,              # water [m^2/s]
}
PARAMS = (
    Param("preset", str, "b", "the seed's case: a (front) or b (wall pressure)", choices=("a", "b")),
    Param("l", float, None, "column width [m] (default: the preset's)", minimum=0.0, unit=" m"),
    Param("h", float, None, "column height [m] (default: the preset's)", minimum=0.0, unit=" m"),
    Param("w", float, None, "tank length [m] (default: the preset's)", minimum=0.0, unit=" m"),
    Param("tank_height", float, None, "tank wall height [m] (default: 2h for a, 3h for b)",
          minimum=0.0, unit=" m"),
    Param("dt_star", float, None, "fixed time step dt sqrt(g/h) (default 0.008, the seed's); "
          "--courant C switches to the adaptive step", minimum=0.0),
    Param("probe", str, (), "extra wall-pressure probe NAME=X,Y [m] (repeatable)", repeat=True),
    Param("rho0", float, 1000.0, "density [kg/m^3]", minimum=0.0),
    Param("g", float, 9.81, "gravity [m/s^2]", minimum=0.0),
)
BUILTIN_PROBES = ("p1", "front", "column_height", "volume")


def _parse_probe(text, w, top):
    match = re.fullmatch(r"([A-Za-z_][A-Za-z0-9_]*)=([^,]+),([^,]+)", text.strip())
    if not match:
        raise ConfigError(f"--probe {text!r}: expected NAME=X,Y with X, Y in metres, e.g. "
                          "--probe p2=3.2196,0.3")
    name = match.group(1)
    if name in BUILTIN_PROBES or name == "time":
        raise ConfigError(f"--probe {text!r}: the name {name!r} is taken by a built-in probe "
                          f"({', '.join(BUILTIN_PROBES)}); choose another")
    try:
        x, y = float(match.group(2)), float(match.group(3))
    except ValueError:
        raise ConfigError(f"--probe {text!r}: X and Y must be numbers in metres") from None
    if not (0.0 <= x <= w and 0.0 <= y <= top):
        raise ConfigError(f"--probe {text!r}: ({x:g}, {y:g}) m is outside the tank "
                          f"[0, {w:g}] x [0, {top:g}] m")
    return name, x, y


def build(params, numerics):
    """The column of preset --preset in its tank: the fluid block on the dx lattice, the tank
    walls with three dummy layers, probes p1 (right wall), front, column_height, volume and
    each --probe, and the metrics (validation.dam_break.metrics). Reads preset, l, h, w,
    tank_height [m] (each defaulting to the preset's), dx [m] (default min(l, h) / 40),
    dt_star, probe, rho0 [kg/m^3], g [m/s^2], t_end [s] and the run settings (scene_settings);
    numerics: the run's pressure_system.Numerics. Returns the Scene."""
    preset = PRESETS[params["preset"]]
    l_requested = params["l"] if params["l"] is not None else preset["l"]
    h_requested = params["h"] if params["h"] is not None else preset["h"]
    w = params["w"] if params["w"] is not None else preset["w"]
    top = (params["tank_height"] if params["tank_height"] is not None
           else preset["tank_height"] / preset["h"] * h_requested)
    dx = params["dx"] if params["dx"] is not None else min(l_requested, h_requested) / 40.0
    rho0, g = params["rho0"], params["g"]
    # the column is the nearest whole number of spacings each way (particles on the dx lattice,
    # volume dx^2); l and h are the sizes really filled (the requested ones when whole). The
    # checks, the probe height and the physics scales (front / l, p / (rho g h), sqrt(h/g))
    # all use these: they describe the fluid that is there
    fill_l = lattice_fill(l_requested, dx, "--l", "the column is {} m wide")
    fill_h = lattice_fill(h_requested, dx, "--h", "the column is {} m high")
    nx, ny = fill_l.count, fill_h.count
    l, h = fill_l.length, fill_h.length

    def filled(option, requested, fill):     # "--l 1 m" or "--l 1 m, filled 0.99 m"
        return f"{option} {requested:g} m" + (f", filled {fill.length:g} m" if fill.warning
                                              else "")

    if w < l + 2 * dx:
        raise ConfigError(f"--w {w:g} m: the tank must be longer than the column "
                          f"({filled('--l', l_requested, fill_l)}) by at least two spacings "
                          f"({2 * dx:g} m)")
    if top < h:
        raise ConfigError(f"--tank-height {top:g} m is below the column height "
                          f"{filled('--h', h_requested, fill_h)}; raise --tank-height or lower --h")
    if min(nx, ny) < 4:
        raise ConfigError(f"--dx {dx:g} m leaves fewer than 4 particles across the column "
                          f"({min(nx, ny)} across {min(l_requested, h_requested):g} m); use "
                          f"--dx <= {min(l_requested, h_requested) / 4:g}")
    if max(nx, ny) > 2000:
        raise ConfigError(f"--dx {dx:g} m gives more than 2000 particles along the column "
                          f"({max(nx, ny)} along {max(l_requested, h_requested):g} m); use a "
                          "larger --dx")
    fluid, _ = fluid_block(dx, dx, nx, ny, dx, rho0)
    tank = rectangular_tank(w, top, dx, n_dummy=3, rho0=rho0, exact=False)
    particles = assemble_scene_particles([fluid, tank])
    time_scale = math.sqrt(h / g)
    probes = {"p1": WallPressure(w, PROBE_HEIGHT * h), "front": SurgeFront(0.0),
              "column_height": ColumnHeight(0.0, 0.0), "volume": FluidVolume()}
    for spec in params["probe"]:
        name, x, y = _parse_probe(spec, w, top)
        if name in probes:
            raise ConfigError(f"--probe {spec!r}: the name {name!r} is given twice")
        probes[name] = WallPressure(x, y)
    t_end = params["t_end"] if params["t_end"] is not None else preset["t_star_end"] * time_scale
    fixed_dt = (params["dt_star"] if params["dt_star"] is not None else DT_STAR) * time_scale
    info = {"preset": params["preset"], "l": l, "h": h, "l_requested": l_requested,
            "h_requested": h_requested, "w": w, "tank_height": top,
            "probe_p1": [w, PROBE_HEIGHT * h], "time_scale_s": time_scale, "nx": nx, "ny": ny,
            "resolution": f"{min(nx, ny)}x{max(nx, ny)}", "front_shift_T": validation.FRONT_SHIFT,
            "impact_level": validation.IMPACT_LEVEL,
            # the potential energy the collapse can release [J/m]: the column against the
            # same area spread over the tank, rho g A (h - A / w) / 2
            "releasable_energy": rho0 * g * l * h * (h - l * h / w) / 2.0}
    metrics = functools.partial(validation.metrics, preset=params["preset"], l=l, h=h, rho0=rho0,
                                g=g)
    return Scene(particles=particles, dx=dx, numerics=numerics, rho0=rho0, gravity=(0.0, -g),
                 t_end=t_end, fixed_dt=fixed_dt, time_scale=time_scale, **scene_settings(params),
                 snapshot_every=t_end / 40.0 if t_end > 0 else None,
                 domain=(-4 * dx, w + 4 * dx, -4 * dx, 10.0 * top + 1.0),
                 probes=probes, metrics=metrics, info=info,
                 warnings=[f.warning for f in (fill_l, fill_h) if f.warning])
