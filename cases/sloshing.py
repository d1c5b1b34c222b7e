"""Violent sloshing in a swaying tank (Zheng et al. 2017, Sec. 6.2; isph_r_method.md 6).

Tank l = 0.6 m long and 0.3 m high, filled to d = 0.12 m, swayed as X = a0 (1 - cos(2 pi t/T0))
with a0 = 0.05 m and T0 = 1.5 s (the first linear mode is T1 = 1.17 s). Particles: --ny over the
depth (the seed's 20x100 ... 50x250 are --ny 20 ... 50). The pressure sensor p1 is on the left
wall at h1/l = 0.1667 (0.1 m above the bed) and moves with the tank. The tank is closed (a
roof row with its dummies): with the seed's a0 the run-up reaches the roof.

--frame inertial (default): the tank's walls and dummies move with the sway law and carry its
velocity into the Neumann condition. --frame tank: fixed walls and the body force
(-A(t), 0) added to gravity. The pressure is the same in both (tested).
"""
import math

import numpy as np

from isph_petsc.config import ConfigError, Param
from isph_petsc.geometry import assemble_scene_particles, fluid_block, lattice_count, rectangular_tank
from isph_petsc.motion import Sway
from isph_petsc.particles import FLUID
from isph_petsc.probes import FluidVolume, MovingWallPressure, WallPressure
from isph_petsc.scene import Scene

NAME = "sloshing"
DESCRIPTION = "swaying tank (seed Sec. 6.2): l = 0.6 m, fill 0.12 m, a0 = 0.05 m, T0 = 1.5 s, p1 on the left wall"
PARAMS = (
    Param("ny", int, 20, "particles over the fill depth (the seed's 20 ... 50)", minimum=4,
          min_inclusive=True, maximum=500),
    Param("length", float, 0.6, "tank length l [m]", minimum=0.0, unit=" m"),
    Param("height", float, 0.3, "tank height [m]", minimum=0.0, unit=" m"),
    Param("depth", float, 0.12, "fill depth d [m]", minimum=0.0, unit=" m"),
    Param("a0", float, 0.05, "sway amplitude [m]", minimum=0.0, min_inclusive=True, unit=" m"),
    Param("period", float, 1.5, "sway period T0 [s]", minimum=0.0, unit=" s"),
    Param("frame", str, "inertial", "moving walls (inertial) or fixed walls with a body force "
          "(tank)", choices=("inertial", "tank")),
    Param("dt_star", float, None, "fixed dt sqrt(g/d) (default 0.008, the seed's)", minimum=0.0),
    Param("rho0", float, 1000.0, "density [kg/m^3]", minimum=0.0),
    Param("g", float, 9.81, "gravity [m/s^2]", minimum=0.0),
)
PROBE_HEIGHT = 0.1667        # h1 / l, left wall


def build(prm, numerics):
    L, H, d = prm["length"], prm["height"], prm["depth"]
    if d >= H:
        raise ConfigError(f"--depth {d:g} m must be below the tank --height {H:g} m")
    dx = d / prm["ny"]
    if prm["dx"] is not None and abs(prm["dx"] - dx) > 1e-9 * dx:
        raise ConfigError(f"--dx {prm['dx']:g} contradicts --ny {prm['ny']} (depth {d:g} m gives "
                          f"dx = {dx:g} m); give one of them")
    nx = lattice_count(L, dx, "--length") - 1
    rho0, g = prm["rho0"], prm["g"]
    fluid, _ = fluid_block(dx, dx, nx, prm["ny"], dx, rho0)
    tank = rectangular_tank(L, H, dx, n_dummy=3, rho0=rho0, exact=False, closed=True)
    ps = assemble_scene_particles([fluid, tank])
    law = Sway(prm["a0"], prm["period"])
    y1 = PROBE_HEIGHT * L
    tscale = math.sqrt(d / g)
    t_end = prm["t_end"] if prm["t_end"] is not None else 7.0
    scene = Scene(particles=ps, dx=dx, numerics=numerics, rho0=rho0, gravity=(0.0, -g), nu=1e-6,
                  t_end=t_end, time_scale=tscale, shifting=2.0, gamma=0.05,
                  fixed_dt=(prm["dt_star"] if prm["dt_star"] is not None else 0.008) * tscale,
                  snapshot_every=t_end / 70.0 if t_end > 0 else None,
                  info={"length": L, "height": H, "depth": d, "a0": prm["a0"],
                        "period": prm["period"], "frame": prm["frame"], "probe_p1": [0.0, y1]})
    if prm["frame"] == "inertial":
        scene.wall_motion = [(ps.kind != FLUID, law)]      # the whole tank, rigidly
        scene.probes = {"p1": MovingWallPressure(0.0, y1, law)}
        # the box the swaying tank sweeps: a particle leaving it went through a wall (removed)
        scene.domain = (-4 * dx, L + 2 * abs(prm["a0"]) + 4 * dx, -4 * dx, 10 * H)
    else:
        scene.body_force = lambda t: (-law.state(t)[2][0], 0.0)
        scene.probes = {"p1": WallPressure(0.0, y1)}
        scene.domain = (-4 * dx, L + 4 * dx, -4 * dx, 10 * H)
    scene.probes["volume"] = FluidVolume()

    def metrics(ps, hist):
        t, p = hist["time"], hist["p1"] / (rho0 * g * d)
        out = {"p1_max_over_rho_g_d": float(np.max(p)) if len(p) else 0.0,
               "volume_change_rel": float(hist["volume"][-1] / hist["volume"][0] - 1.0)}
        # impact peaks: local maxima of p1 above half the record's maximum, one per period
        if len(t) > 10 and t[-1] > 2 * prm["period"]:
            peaks = []
            T0 = prm["period"]
            for k in range(1, int(t[-1] / T0)):
                w = (t >= k * T0 - 0.5 * T0) & (t < k * T0 + 0.5 * T0)
                if w.any():
                    peaks.append(float(t[w][np.argmax(p[w])]))
            if len(peaks) > 2:
                iv = np.diff(peaks[1:])
                out["p1_peak_times"] = peaks
                out["p1_peak_interval_mean"] = float(iv.mean())
                out["p1_peak_interval_rel_err"] = float(iv.mean() / T0 - 1.0)
        return out

    scene.metrics = metrics
    return scene
