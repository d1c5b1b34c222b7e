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
             the record up to the first particle lost (faltinsen_comparison).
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
import dataclasses
import math

import numpy as np

from isph_petsc import refdata
from isph_petsc.config import ConfigError, Param
from isph_petsc.geometry import assemble_scene_particles, fluid_block, lattice_fill, rectangular_tank
from isph_petsc.motion import Sway
from isph_petsc.particles import FLUID
from isph_petsc.pressure_system import with_case_defaults
from isph_petsc.probes import FluidVolume, MovingWallPressure, WallPressure, WaveGauge
from isph_petsc.scene import Scene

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
PROBE_HEIGHT = 0.1667        # seed: p1 at h1 / l on the left wall
P1_FALTINSEN = 0.1           # faltinsen: p1 on the left wall, m above the bed
GAUGE_X = 0.05               # faltinsen: the record's gauge, m from the left wall
FALTINSEN_DATA = "faltinsen2000_sloshing_elevation.csv"     # in the shared data folder (refdata)


def build(prm, numerics):
    # measured (docs/design_findings.md): with the MLS centre a 42 kPa single-row spike at
    # 0.85 s (seed, ny 20); with quadratic MLS in the rows next to the free surface a
    # checkerboard pressure mode under the crowded surface near the walls (Faltinsen, ny 26:
    # first spike 0.81 s, blow-up 1.9 s); nodal centre + linear surface rows run the record
    numerics = with_case_defaults(numerics, prm, centre="nodal", surface_linear=True)
    if prm["n_theta"] is None and numerics.centre == "nodal":
        numerics = dataclasses.replace(numerics, n_theta=4)
    pre = PRESETS[prm["preset"]]
    v = {k: prm[k] if prm[k] is not None else pre[k] for k in PRESET_KEYS}
    L, H, d_req = v["length"], v["height"], v["depth"]
    fill = None
    if prm["ny"] is None and prm["dx"] is not None:
        # --dx: the depth holds the nearest whole number of rows; d is the depth really filled,
        # and the still level, the time scale and p / (rho g d) use it (the fluid that is
        # there). A whole depth keeps dx = d / ny, as with --ny (runs unchanged bit for bit)
        fill = lattice_fill(d_req, prm["dx"], "--depth", "the fill is {} m deep",
                            unit="rows of particles")
        ny, d = fill.count, fill.length
        dx = prm["dx"] if fill.warning else d / ny
        if ny < 4:
            raise ConfigError(f"--dx {prm['dx']:g} m leaves fewer than 4 particles over the fill "
                              f"depth ({ny} over --depth {d_req:g} m); use --dx <= "
                              f"{d_req / 4:g} or give --ny")
    else:
        ny, d = v["ny"], d_req
        dx = d / ny
        if prm["dx"] is not None and abs(prm["dx"] - dx) > 1e-9 * dx:
            raise ConfigError(f"--dx {prm['dx']:g} contradicts --ny {ny} (depth {d:g} m gives "
                              f"dx = {dx:g} m); give one of them")
    if d >= H:
        raise ConfigError(f"--depth {d_req:g} m must be below the tank --height {H:g} m"
                          + (f" (filled {d:g} m with dx = {dx:g} m)" if d != d_req else ""))
    # fluid columns centred between the walls: at x = dx, 2 dx, ... when l is a whole number
    # of spacings, else the nearest whole number with the gaps shared equally
    nx = int(round(L / dx)) - 1
    if nx < 2:
        raise ConfigError(f"--length {L:g} m holds fewer than 3 spacings dx = {dx:g} m")
    whole = abs(L / dx - (nx + 1)) <= 1e-6 * (nx + 1)
    x0 = dx if whole else 0.5 * (L - (nx - 1) * dx)
    rho0, g = prm["rho0"], prm["g"]
    fluid, _ = fluid_block(x0, dx, nx, ny, dx, rho0)
    tank = rectangular_tank(L, H, dx, n_dummy=3, rho0=rho0, exact=False, closed=pre["closed"])
    ps = assemble_scene_particles([fluid, tank])
    law = Sway(v["a0"], v["period"], pre["direction"])
    faltinsen = prm["preset"] == "faltinsen"
    y1 = P1_FALTINSEN if faltinsen else PROBE_HEIGHT * L
    y_still = d + 0.5 * dx                   # the top of the still lattice's cells
    tscale = math.sqrt(d / g)
    t_end = prm["t_end"] if prm["t_end"] is not None else pre["t_end"]
    info = {"preset": prm["preset"], "length": L, "height": H, "depth": d,
            "depth_requested": d_req, "a0": v["a0"],
            "period": v["period"], "direction": list(pre["direction"]), "closed": pre["closed"],
            "frame": prm["frame"], "ny": ny, "nx": nx, "fluid_x0": x0, "probe_p1": [0.0, y1]}
    if faltinsen:
        info.update({"probe_eta": [GAUGE_X, y_still], "still_level": y_still})
    scene = Scene(particles=ps, dx=dx, numerics=numerics, rho0=rho0, gravity=(0.0, -g), nu=1e-6,
                  t_end=t_end, time_scale=tscale, shifting=2.0, gamma=0.05,
                  fixed_dt=(prm["dt_star"] if prm["dt_star"] is not None
                            else DT_STAR * min(1.0, pre["ny"] / ny)) * tscale,
                  snapshot_every=t_end / 70.0 if t_end > 0 else None, info=info,
                  warnings=[fill.warning] if fill is not None and fill.warning else [])
    if prm["frame"] == "inertial":
        scene.wall_motion = [(ps.kind != FLUID, law)]      # the whole tank, rigidly
        scene.probes = {"p1": MovingWallPressure(0.0, y1, law)}
        if faltinsen:
            scene.probes["eta"] = WaveGauge(GAUGE_X, y_still, law)
        # the box the swaying tank sweeps: a particle leaving it went through a wall (removed)
        sweep = 2.0 * abs(v["a0"]) * law.e[0]
        scene.domain = (min(0.0, sweep) - 4 * dx, L + max(0.0, sweep) + 4 * dx, -4 * dx, 10 * H)
    else:
        scene.body_force = lambda t: tuple(-law.state(t)[2])
        scene.probes = {"p1": WallPressure(0.0, y1)}
        if faltinsen:
            scene.probes["eta"] = WaveGauge(GAUGE_X, y_still)
        scene.domain = (-4 * dx, L + 4 * dx, -4 * dx, 10 * H)
    scene.probes["volume"] = FluidVolume()

    def metrics(ps, hist):
        t, p = hist["time"], hist["p1"] / (rho0 * g * d)
        out = {"p1_max_over_rho_g_d": float(np.max(p)) if len(p) else 0.0,
               "volume_change_rel": float(hist["volume"][-1] / hist["volume"][0] - 1.0)}
        T0 = v["period"]
        if not faltinsen:       # its p1 (0.83 rho g d at rest) never dries: no impacts to time
            out.update(impact_periodicity(t, p, T0))
        if faltinsen:
            out.update(faltinsen_comparison(t, hist["eta"], hist["volume"], T0))
            out.update(linear_reference(out, t, hist["eta"], L, d, v["a0"], T0,
                                        pre["direction"][0], g))
        return out

    scene.metrics = metrics
    return scene


SMOOTH_S = 0.05              # [s] running mean of p1 before impacts are timed (the raw signal
                             # carries particle-scale spikes of several rho g d in wet phases)
IMPACT_LEVEL = 0.5           # p1 / (rho g d) that marks a wall impact on the smoothed signal


def smoothed(t, p, window=SMOOTH_S):
    """Running mean of p over ``window`` seconds (uniform samples, the fixed dt)."""
    t, p = np.asarray(t, float), np.asarray(p, float)
    if t.size < 3:
        return p.copy()
    n = max(1, int(round(window / float(np.median(np.diff(t))))))
    return np.convolve(p, np.ones(n) / n, mode="same")


def impact_periodicity(t, p, T0, level=IMPACT_LEVEL):
    """Times at which the smoothed p1/(rho g d) rises through ``level`` after a dry phase (below
    level/5 for at least T0/4): the wall impacts. The intervals after the first (start-up) one
    are compared with the forcing period T0."""
    t = np.asarray(t, float)
    ps = smoothed(t, p)
    out = {}
    if t.size < 10:
        return out
    onsets, dry_since = [], None
    for k in range(t.size):
        if ps[k] < 0.2 * level:
            dry_since = t[k] if dry_since is None else dry_since
        elif ps[k] >= level and dry_since is not None:
            if t[k] - dry_since >= 0.25 * T0:
                onsets.append(float(t[k]))
            dry_since = None
    out["p1_impact_times"] = onsets
    if len(onsets) >= 3:
        iv = np.diff(onsets[1:])
        out["p1_impact_intervals"] = [float(v) for v in np.diff(onsets)]
        out["p1_impact_interval_mean"] = float(iv.mean())
        out["p1_impact_interval_rel_err"] = float(iv.mean() / T0 - 1.0)
        out["p1_impact_interval_max_rel_err"] = float(np.max(np.abs(iv / T0 - 1.0)))
    out["p1_smoothed_max"] = float(ps.max())
    return out


RESAMPLE_DT = 0.002          # [s] common grid of the model and the record for the comparison
ACCEPT = 0.10                # issue 4: amplitude and phase within 10 %


def _lag(tg, ed, tm, eta_m, lags):
    """The lag (from ``lags``) that maximises the normalised cross-correlation
    C = sum a b / sqrt(sum a^2 sum b^2) of the model shifted by it, a = eta_m(t + lag), with
    the record b = ed on the grid tg, and that C. Only the grid points where t + lag lies
    inside the model's record count."""
    best = (math.nan, -math.inf)
    for lag in lags:
        s = (tg + lag >= tm[0]) & (tg + lag <= tm[-1])
        if np.count_nonzero(s) < 10:
            continue
        a, b = np.interp(tg[s] + lag, tm, eta_m), ed[s]
        den = math.sqrt(float(np.dot(a, a) * np.dot(b, b)))
        c = float(np.dot(a, b)) / den if den > 0 else -math.inf
        if c > best[1]:
            best = (float(lag), c)
    return best


def linear_elevation(t, x, length, depth, a0, T0, direction_x, g=9.81, modes=60):
    """Linear potential-flow sloshing from rest (no damping): the free-surface elevation at x
    (from the left wall) of a tank length x depth swaying as X(t) = direction_x a0 (1 - cos wt).
    In the tank frame eta = sum over odd n of b_n(t) cos(k_n x), k_n = n pi / length, with
        b_n'' + s_n^2 b_n = -(s_n^2 / g) c_n X''(t),  s_n^2 = g k_n tanh(k_n depth),
    c_n = -4 length / (n pi)^2 the cosine coefficients of x (even modes are not forced), so
        b_n = F_n / (s_n^2 - w^2) (cos wt - cos s_n t),  F_n = -(s_n^2 / g) c_n direction_x a0 w^2
    (e.g. Faltinsen & Timokha, Sloshing, 2009, ch. 5). A reference for the model at small
    a0 (where it must agree) and, at the Faltinsen amplitude, for how far nonlinearity and
    dissipation move the record from it."""
    t = np.asarray(t, float)
    w = 2.0 * math.pi / T0
    eta = np.zeros_like(t)
    for n in range(1, 2 * modes, 2):
        k = n * math.pi / length
        s2 = g * k * math.tanh(k * depth)
        c = -4.0 * length / (n * math.pi) ** 2
        F = -(s2 / g) * c * direction_x * a0 * w * w
        eta += F / (s2 - w * w) * (np.cos(w * t) - np.cos(math.sqrt(s2) * t)) * math.cos(k * x)
    return eta


def linear_reference(m, t, eta, length, depth, a0, T0, direction_x, g):
    """Linear theory (linear_elevation at the record's gauge) over the span the Faltinsen
    comparison used (m["eta_compared_span_s"]): its rms against the record's and the model's."""
    if "eta_compared_span_s" not in m:
        return {}
    t0, t1 = m["eta_compared_span_s"]
    tg = np.arange(t0, t1, RESAMPLE_DT)
    lin = linear_elevation(tg, GAUGE_X, length, depth, a0, T0, direction_x, g)
    rms_lin = float(np.sqrt(np.mean(lin * lin)))
    gm = np.interp(tg, np.asarray(t, float), np.asarray(eta, float))
    return {"eta_rms_linear_m": rms_lin,
            "eta_rms_ratio_linear_over_data": rms_lin / m["eta_rms_data_m"],
            "eta_rms_ratio_model_over_linear": m["eta_rms_model_m"] / rms_lin,
            "eta_correlation_model_linear": float(np.corrcoef(gm, lin)[0, 1])}


def faltinsen_comparison(t, eta, volume, T0):
    """faltinsen_metrics up to the first particle lost (volume below its initial value): fluid
    that left through a wall makes the rest of the record no result."""
    lost = np.flatnonzero(np.asarray(volume) < volume[0]) if len(volume) else []
    if len(lost) == 0:
        return faltinsen_metrics(t, eta, T0)
    n = max(int(lost[0]), 1)
    out = {"eta_compared_until_first_loss_s": float(t[n - 1])}
    out.update(faltinsen_metrics(t[:n], eta[:n], T0))
    return out


def faltinsen_metrics(t, eta, T0):
    """The elevation eta(t) against Faltinsen et al. (2000). Both are interpolated linearly on
    a common grid (RESAMPLE_DT) over the span where both exist, [t_d0, min(t_d1, t[-1])],
    t[-1] being the last sample before the first non-finite eta, if any (eta_finite_until_s):
      eta_rms_ratio        rms(eta_model) / rms(eta_data) over the span (record amplitude)
      eta_range_ratio      per forcing period [k T0, (k+1) T0) inside the span: the model's
                           (max - min) / the data's; _mean and _max_dev (max |ratio - 1|)
      eta_phase_lag_T      lag / T0 of the model behind the data (> 0: late) that maximises
                           the normalised cross-correlation of eta_model(t + lag) with
                           eta_data(t) (_lag), lags in [-T0/2, T0/2] in grid steps;
                           eta_correlation: its maximum (1 for identical shapes)
      eta_phase_lag_T_per_period   the same lag within each period window
      eta_mean_offset      mean(eta_model - eta_data) [m] over the span
      eta_at_t0            the gauge's reading at t = 0 (still water: the still-level check)
    and acceptance: |eta_rms_ratio - 1| and |eta_phase_lag_T| below ACCEPT."""
    t, eta = np.asarray(t, float), np.asarray(eta, float)
    out = {"eta_at_t0": float(eta[0]) if len(eta) else math.nan}
    d = refdata.load(FALTINSEN_DATA)
    if d is None or len(t) < 10:
        return out
    td, ed = d[1][:, 0], d[1][:, 1]
    bad = np.flatnonzero(~np.isfinite(eta))
    if bad.size:                       # a dry gauge or a blown-up run: the finite part only
        out["eta_nonfinite_samples"] = int(bad.size)
        out["eta_finite_until_s"] = float(t[bad[0]])
        t, eta = t[: bad[0]], eta[: bad[0]]
        if len(t) < 10:
            return out
    t1 = min(td[-1], t[-1])
    if t1 - td[0] < T0:
        return out
    tg = np.arange(td[0], t1, RESAMPLE_DT)
    gm, gd = np.interp(tg, t, eta), np.interp(tg, td, ed)
    rms = lambda a: float(np.sqrt(np.mean(a * a)))
    out["eta_compared_span_s"] = [float(tg[0]), float(tg[-1])]
    out["eta_rms_model_m"], out["eta_rms_data_m"] = rms(gm), rms(gd)
    out["eta_rms_ratio"] = rms(gm) / rms(gd)
    out["eta_mean_offset"] = float(np.mean(gm - gd))
    ratios, lags_k = [], []
    step = RESAMPLE_DT
    lags = np.arange(-0.5 * T0, 0.5 * T0 + 0.5 * step, step)
    for k in range(int(t1 / T0)):
        w = (tg >= k * T0) & (tg < (k + 1) * T0)
        if np.count_nonzero(w) < 10:
            continue
        ratios.append(float(np.ptp(gm[w]) / np.ptp(gd[w])))
        lags_k.append(_lag(tg[w], gd[w], t, eta, lags)[0] / T0)
    if ratios:
        r = np.array(ratios)
        out["eta_range_ratio_per_period"] = ratios
        out["eta_range_ratio_mean"] = float(r.mean())
        out["eta_range_ratio_max_dev"] = float(np.max(np.abs(r - 1.0)))
        out["eta_phase_lag_T_per_period"] = lags_k
    lag, c = _lag(tg, gd, t, eta, lags)
    out["eta_phase_lag_T"] = lag / T0
    out["eta_correlation"] = c
    out["eta_acceptance"] = {
        "amplitude_rms_within_10pct": bool(abs(out["eta_rms_ratio"] - 1.0) < ACCEPT),
        "phase_within_10pct_T": bool(abs(lag / T0) < ACCEPT)}
    return out
