"""The dam break against its records (Zheng et al. 2017, Sec. 6.1): the surge front of preset a
against Martin & Moyce (1952), the right-wall pressure p1 of preset b against Buchner (2002)
(refdata.MARTIN_MOYCE, refdata.BUCHNER): the case's metrics and figures."""
import math

import numpy as np

from .. import refdata
from ..figures import snapshot_panels

IMPACT_LEVEL = 0.25          # p/(rho g h) that marks the impact: above the record's +-0.16 noise
FRONT_SHIFT = 0.15           # stated constant time shift in T for the Martin & Moyce comparison
PLATEAU = (3.5, 5.5)         # the window of t sqrt(g/h) over which the wall pressure is averaged
PRESSURE_SMOOTH = 0.1        # running mean of the wall pressure in the figure, in t sqrt(g/h)
# running mean of the model's p1 for the arrival's sensitivity figure, in t sqrt(g/h): a
# monotone rise crosses at most half of it (0.02) later, less than the record's rise time
# (0.26 -> 0.55 rho g h in 0.09), and it spans 5 steps at the seed's dt sqrt(g/h) = 0.008, so
# that a single step's spike over IMPACT_LEVEL does not cross
IMPACT_SMOOTH = 0.04


def impact_time(t, p, level=IMPACT_LEVEL):
    """The first time of ``t`` (any unit) at which p (p/(rho g h)) reaches ``level``; NaN if
    it never does."""
    k = np.flatnonzero(p >= level)
    return float(t[k[0]]) if k.size else math.nan


def running_mean(t, p, width):
    """The centred running mean of p over ``width`` in the unit of t (t evenly spaced, as the
    probes are at a fixed step; at an adaptive step the median spacing sets the count)."""
    if len(t) < 2:
        return np.asarray(p, float)
    n = max(1, int(round(width / max(float(np.median(np.diff(t))), 1e-300))))
    return np.convolve(p, np.ones(n) / n, mode="same")


def front_comparison(T, Z, shift=FRONT_SHIFT, t_max=3.0):
    """Relative deviation of the simulated front Z(T - shift) from Martin & Moyce at every
    data point with T < t_max (Z = front / l, T = t sqrt(2g/l)): {T_data: rel. error}, or
    None without the data."""
    record = refdata.load(refdata.MARTIN_MOYCE)
    if record is None or len(T) < 2:
        return None
    T_data, Z_data = record[1][:, 0], record[1][:, 1]
    compared = (T_data < t_max) & (T_data - shift <= T[-1])
    return {float(a): float(np.interp(a - shift, T, Z) / b - 1.0)
            for a, b in zip(T_data[compared], Z_data[compared])}


def _front_metrics(t, history, l, g):
    """Preset a: the front Z = front / l and the residual column H / l at T = 1, 2, 3 and the
    front's deviation from Martin & Moyce (front_comparison), also for shifts 0.1 ... 0.2."""
    T = t * math.sqrt(2 * g / l)
    Z = history["front"] / l
    comparison = front_comparison(T, Z)
    out = {"front_Z_at_T": {f"{x:g}": float(np.interp(x, T, Z)) for x in (1.0, 2.0, 3.0)
                            if x <= T[-1]},
           "column_H_at_T": {f"{x:g}": float(np.interp(x, T, history["column_height"] / l))
                             for x in (1.0, 2.0, 3.0) if x <= T[-1]}}
    if comparison:
        out["front_shift_T"] = FRONT_SHIFT
        out["front_error_rel"] = comparison
        out["front_error_max_rel"] = float(max(abs(v) for v in comparison.values()))
        # sensitivity to the stated shift over the customary range 0.1-0.2
        out["front_error_max_rel_by_shift"] = {
            f"{shift_T:g}": float(max(abs(v) for v in
                                      front_comparison(T, Z, shift=shift_T).values()))
            for shift_T in (0.1, 0.15, 0.2)}
    return out


def metrics(particles, history, *, preset, l, h, rho0, g):
    """The run's checks from the probe history (the particles are not read): the volume change;
    preset a the front against Martin & Moyce; p1 / (rho g h) (column height h [m], width l
    [m], rho0 [kg/m^3], g [m/s^2]): its impact time in t sqrt(g/h), its mean over PLATEAU and
    its maximum; preset b the same of the Buchner record and the differences."""
    t = history["time"]
    out = {"volume_change_rel": float(history["volume"][-1] / history["volume"][0] - 1.0)
           if len(t) else 0.0}
    if len(t) < 2:
        return out
    if preset == "a":
        out.update(_front_metrics(t, history, l, g))
    t_star = t / math.sqrt(h / g)
    p = history["p1"] / (rho0 * g * h)
    out["p1_impact_t_star"] = impact_time(t_star, p)
    out["p1_impact_t_star_smoothed"] = impact_time(t_star, running_mean(t_star, p,
                                                                        IMPACT_SMOOTH))
    window = (t_star >= PLATEAU[0]) & (t_star <= PLATEAU[1])
    if window.any():
        out["p1_plateau_mean"] = float(p[window].mean())
    out["p1_max"] = float(p.max())
    record = refdata.load(refdata.BUCHNER)
    if preset == "b" and record is not None:
        t_record, p_record = record[1][:, 0], record[1][:, 1]
        out["record_impact_t_star"] = impact_time(t_record, p_record)
        out["impact_time_diff"] = out["p1_impact_t_star"] - out["record_impact_t_star"]
        out["impact_time_diff_smoothed"] = (out["p1_impact_t_star_smoothed"]
                                            - out["record_impact_t_star"])
        record_window = (t_record >= PLATEAU[0]) & (t_record <= PLATEAU[1])
        out["record_plateau_mean"] = float(p_record[record_window].mean())
        if "p1_plateau_mean" in out:
            out["plateau_diff_rel"] = out["p1_plateau_mean"] / out["record_plateau_mean"] - 1.0
    return out


def wall_pressure_figure(run):
    """Every wall-pressure probe p / (rho g h) against t sqrt(g/h), raw and smoothed, with the
    Buchner record (preset b) and the plateau window: [path of stem_pressure_probe.png]."""
    if not run.has_history:
        return []
    info, rho0, g = run.info, run.rho0, run.g
    h = float(info["h"])
    probes = run.probes
    t_star = run.time / np.sqrt(h / g)
    preset = info.get("preset")
    fig, ax = run.plt.subplots(figsize=(7.5, 3.8))
    for k in probes:
        if k in ("time", "front", "column_height", "volume"):
            continue
        p_probe = probes[k][...] / (rho0 * g * h)
        ax.plot(t_star, p_probe, lw=0.6, alpha=0.6, label=f"ISPH_R {k}")
        if t_star.size > 10:
            # the same running mean over 0.1 in t sqrt(g/h) one would apply to the record
            ax.plot(t_star, running_mean(t_star, p_probe, PRESSURE_SMOOTH),
                    lw=1.4, label=f"{k}, running mean over 0.1")
    record = refdata.load(refdata.BUCHNER)
    if record is not None and preset == "b":
        ax.plot(record[1][:, 0], record[1][:, 1], "ko", ms=3, mfc="none",
                label="Buchner (2002) record")
    ax.set_xlabel("t sqrt(g/h)")
    ax.set_ylabel("p / (rho g h)")
    ax.set_xlim(0, max(t_star.max(), 1e-9))
    ax.axvspan(*PLATEAU, color="0.92", zorder=-1, label="plateau window")
    ax.legend(fontsize=8)
    ax.set_title(f"dam break ({preset}): wall pressure, {info.get('resolution', '')}")
    return [run.save(fig, "pressure_probe")]


def front_figure(run):
    """The surge front Z = x / l and the residual column H / l against T = t sqrt(2g/l), with
    Martin & Moyce and the front shifted by the stated shift (preset a):
    [path of stem_front.png]."""
    if not run.has_history:
        return []
    info, g = run.info, run.g
    l = float(info["l"])
    probes = run.probes
    preset = info.get("preset")
    T = run.time * np.sqrt(2 * g / l)
    fig, ax = run.plt.subplots(1, 2, figsize=(10, 3.8))
    ax[0].plot(T, probes["front"][...] / l, "b-", lw=1.2, label="ISPH_R front")
    record = refdata.load(refdata.MARTIN_MOYCE)
    if record is not None and preset == "a":
        shift = float(info.get("front_shift_T", 0.0))
        ax[0].plot(T + shift, probes["front"][...] / l, "c--", lw=1,
                   label=f"ISPH_R shifted by {shift:g} in T")
        ax[0].plot(record[1][:, 0], record[1][:, 1], "ko", ms=4, mfc="none",
                   label="Martin & Moyce (1952)")
        ax[0].set_xlim(0, max(T.max() + shift, 3.5))
        ax[0].set_ylim(0, 1.3 * float(np.nanmax(probes["front"][...] / l)))
    ax[0].set_xlabel("T = t sqrt(2g/l)")
    ax[0].set_ylabel("Z = x / l")
    ax[1].plot(T, probes["column_height"][...] / l, "b-", lw=1.2, label="ISPH_R residual column")
    ax[1].set_xlabel("T = t sqrt(2g/l)")
    ax[1].set_ylabel("H / l")
    for a in ax:
        a.legend(fontsize=8)
        a.grid(alpha=0.3)
    fig.suptitle(f"dam break ({preset}): surge front and column height")
    return [run.save(fig, "front")]


def snapshots(run):
    """Pressure p / (rho g h) at up to six snapshot times: [path of stem_snapshots.png]."""
    if not run.has_history:
        return []
    return snapshot_panels(run, float(run.info["h"]), f"dam break ({run.info.get('preset')}): "
                           "pressure")


FIGURES = (wall_pressure_figure, front_figure, snapshots)
