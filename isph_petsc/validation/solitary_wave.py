"""The solitary wave against its references: the gauges on the flat bed against the Boussinesq
solitary wave a sech^2(k (x - c t)) the Goring piston was driven for (seed preset), and the
shoaling gauges against Grilli et al. (1994) (grilli preset; refdata.GRILLI_G0,
refdata.GRILLI_G1_9). The case's metrics and figures."""
import math

import numpy as np

from .. import refdata
from ..figures import snapshot_panels
from ..motion import GoringPiston

# the slope gauges' record starts, in t sqrt(g/h0): the data before them is masked (data README)
GRILLI_T_START = {"g1": 37.0, "g3": 37.5, "g5": 39.35, "g7": 41.333, "g9": 41.7}


def sech2_fit(t, eta):
    """Least-squares fit eta ~ A sech^2(K (t - t0)) over the samples above 10 % of the peak
    around the peak: (A [eta's unit], K [1/t's unit], t0 [t's unit], rms residual), or None
    with too few samples."""
    ok = np.isfinite(eta)
    t, eta = t[ok], eta[ok]
    if t.size < 8:
        return None
    k0 = int(np.argmax(eta))
    A0 = eta[k0]
    if A0 <= 0:
        return None
    lo = k0
    while lo > 0 and eta[lo - 1] > 0.1 * A0:
        lo -= 1
    hi = k0
    while hi < eta.size - 1 and eta[hi + 1] > 0.1 * A0:
        hi += 1
    tt, ee = t[lo:hi + 1], eta[lo:hi + 1]
    if tt.size < 6:
        return None
    from scipy.optimize import curve_fit
    half = tt[ee > 0.5 * A0]
    K0 = 1.76 / max(half[-1] - half[0], 1e-9) if half.size > 1 else 1.0
    f = lambda x, A, K, t0: A / np.cosh(K * (x - t0)) ** 2
    try:
        (A, K, t0), _ = curve_fit(f, tt, ee, p0=(A0, K0, t[k0]), maxfev=5000)
    except RuntimeError:
        return None
    res = float(np.sqrt(np.mean((f(tt, A, K, t0) - ee) ** 2)))
    return float(A), float(abs(K)), float(t0), res


def _gauge_metrics(t, eta, xg, a, law, toe):
    """One gauge at xg [m] (eta [m] at times t [s]): its peak eta / a, the peak's time and
    Goring's [s]; on the flat bed (xg < toe) over the incident wave only, with a sech^2 fit
    (amplitude / a, K / (k c), rms residual / a). None when it has no finite sample."""
    # the incident wave only: until 3/(k c) after Goring's crest would pass (sech^2(3) = 0.01),
    # before the wave reflected from the beach comes back
    if xg < toe:
        win = t <= (xg + law.lam) / law.c + 3.0 / (law.k * law.c)
    else:
        win = np.ones(t.shape, bool)
    if not np.isfinite(eta[win]).any():
        return None
    tw, ew = t[win], eta[win]
    r = {"x": float(xg), "eta_max_over_a": float(np.nanmax(ew) / a),
         "t_peak": float(tw[int(np.nanargmax(ew))]),
         "t_peak_theory": float((xg + law.lam) / law.c)}
    if xg < toe:
        fit = sech2_fit(tw, ew)
        if fit is not None:
            A, K, t0, res = fit
            # theory: eta(x, t) = a sech^2(k (x - c t)) -> K = k c in time
            r.update({"fit_amplitude_over_a": A / a, "fit_K_over_kc": K / (law.k * law.c),
                      "fit_rms_residual_over_a": res / a})
    return r


def metrics(particles, hist, *, preset, a, d, law, gauges, toe, g, rho0=1000.0):
    """The run's checks from the probe history (the particles are not read), for a wave of
    amplitude a [m] in water d [m] deep made by the piston ``law`` (motion.GoringPiston), the
    gauges {name: x [m]}, the slope's toe at x = toe [m], g [m/s^2], rho0 [kg/m^3]: the
    volume change, the maximum of p1 / (rho0 g d), per gauge _gauge_metrics; seed preset the
    largest peak error on the flat bed, grilli the comparison with the record
    (grilli_comparison)."""
    t = hist["time"]
    out = {"volume_change_rel": float(hist["volume"][-1] / hist["volume"][0] - 1.0)
           if len(t) else 0.0}
    if len(t) < 10:
        return out
    p1 = hist["p1"]
    out["p1_max_over_rho_g_d"] = (float(np.nanmax(p1) / (rho0 * g * d)) if np.isfinite(p1).any()
                                  else 0.0)
    per = {}
    for k, xg in gauges.items():
        eta = hist[k]
        if not np.isfinite(eta).any():
            continue
        r = _gauge_metrics(t, eta, xg, a, law, toe)
        if r is not None:
            per[k] = r
    out["gauges"] = per
    if preset == "seed":
        flat = [v for k, v in per.items() if gauges[k] < toe]
        if flat:
            out["amplitude_error_max_rel"] = float(max(abs(v["eta_max_over_a"] - 1.0)
                                                       for v in flat))
    if preset == "grilli":
        out.update(grilli_comparison(t, hist, d, g, per, a))
    return out


def grilli_comparison(t, hist, h0, g, per, a):
    """Peak eta/h0 per gauge against Grilli et al. (1994) (t [s], depth h0 [m], g [m/s^2],
    amplitude a [m]), the model's time shifted so that its g0 peak (the incident crest,
    ``per`` from metrics) falls on the record's g0 peak."""
    d0 = refdata.load(refdata.GRILLI_G0)
    d1 = refdata.load(refdata.GRILLI_G1_9)
    if d0 is None or d1 is None or "g0" not in per:
        return {}
    ts = np.asarray(t) / math.sqrt(h0 / g)
    t0_data = float(d0[1][np.argmax(d0[1][:, 1]), 0])
    shift = t0_data - per["g0"]["t_peak"] / math.sqrt(h0 / g)
    out = {"grilli_time_shift_t_star": shift,
           "grilli_g0_peak_data": float(d0[1][:, 1].max()),
           "grilli_g0_peak_model": float(per["g0"]["eta_max_over_a"] * a / h0)}
    cols = d1[0]
    errs = {}
    for k, t_start in GRILLI_T_START.items():
        col = cols.index(f"eta_over_h0_{k}")
        td, ed = d1[1][:, 0], d1[1][:, col]
        m = td >= t_start
        if not m.any() or k not in hist:
            continue
        peak_d = float(ed[m].max())
        tpk_d = float(td[m][np.argmax(ed[m])])
        # the model's peak within 4 of the record's (aligned) peak time: the incident crest, not
        # a later reflection from the end wall
        win = np.abs(ts + shift - tpk_d) <= 4.0
        eta = np.where(win, hist[k] / h0, np.nan)
        if not np.isfinite(eta).any():
            continue
        peak_m = float(np.nanmax(eta))
        tpk_m = float(ts[int(np.nanargmax(eta))] + shift)
        errs[k] = {"peak_data": peak_d, "peak_model": peak_m, "peak_rel_err": peak_m / peak_d - 1.0,
                   "t_peak_data": tpk_d, "t_peak_model": tpk_m}
    out["grilli_gauges"] = errs
    if errs:
        out["grilli_peak_err_max_rel"] = float(max(abs(v["peak_rel_err"]) for v in errs.values()))
    return out


def _seed_gauges(run):
    """Seed preset: each flat-bed gauge's eta / a against Goring's wave, and p1 on the slope."""
    info, pr, t = run.info, run.probes, run.time
    a, d = float(info["a"]), float(info["d"])
    k, c = float(info["piston_k"]), float(info["celerity"])
    lam = 3.8 / k
    gauges, toe = info["gauges"], float(info["toe"])
    flat = [n for n, x in gauges.items() if x < toe and n in pr]
    fig, axes = run.plt.subplots(len(flat) + 1, 1, figsize=(9, 2.4 * (len(flat) + 1)),
                                 sharex=True, squeeze=False)
    for ax, n in zip(axes[:, 0], flat):
        x = float(gauges[n])
        eta = pr[n][...]
        # Goring's wave: its crest passes x at t = (x + lambda) / c
        th = a / np.cosh(k * (c * t - x - lam)) ** 2
        ax.plot(t, eta / a, "b-", lw=1, label=f"ISPH_R, gauge {n} at x = {x:g} m")
        ax.plot(t, th / a, "r--", lw=1, label="a sech^2(k(ct - x - lambda)) (Boussinesq)")
        ax.set_ylabel("eta / a")
        ok = np.isfinite(eta)
        if ok.any():
            ax.set_title(f"{n}: peak eta/a = {np.nanmax(eta) / a:.3f} at t = "
                         f"{t[int(np.nanargmax(eta))]:.3f} s (theory 1 at "
                         f"{(x + lam) / c:.3f} s)", fontsize=9)
        ax.legend(fontsize=7, loc="upper left")
        ax.grid(alpha=0.3)
    ax = axes[-1, 0]
    ax.plot(t, pr["p1"][...] / (run.rho0 * run.g * d), "b-", lw=0.7,
            label=f"p1 on the slope, {info['probe_p1'][1]:g} m above the bed")
    ax.set_ylabel("p1 / (rho g d)")
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)
    fig.suptitle(f"solitary wave a/d = {a / d:.2f}, ny = {info.get('ny')}", fontsize=10)
    return fig


def _grilli_gauges(run):
    """Grilli preset: each gauge's eta / h0 against the record, in t sqrt(g/h0) shifted as the
    summary's comparison (metrics) aligns the g0 peaks, with each slope gauge's peak error."""
    info, pr, g = run.info, run.probes, run.g
    a, d = float(info["a"]), float(info["d"])
    gauges, toe = info["gauges"], float(info["toe"])
    hist = {n: pr[n][...] for n in pr}
    # the case's own metrics: the same incident-wave window and time shift as the summary
    cmp = metrics(None, hist, preset="grilli", a=a, d=d, law=GoringPiston(a, d, g),
                  gauges=gauges, toe=toe, g=g, rho0=run.rho0)
    shift = cmp.get("grilli_time_shift_t_star", 0.0)
    ts = run.time / math.sqrt(d / g) + shift
    d0, d1 = refdata.load(refdata.GRILLI_G0), refdata.load(refdata.GRILLI_G1_9)
    names = ["g0"] + list(GRILLI_T_START)
    fig, axes = run.plt.subplots(len(names), 1, figsize=(8, 1.9 * len(names)), sharex=False)
    for ax, n in zip(axes, names):
        if n not in hist:
            continue
        ax.plot(ts, hist[n] / d, "b-", lw=1, label=f"ISPH_R {n}")
        if n == "g0" and d0 is not None:
            ax.plot(d0[1][:, 0], d0[1][:, 1], "ko", ms=2.5, mfc="none", label="Grilli et al. 1994")
        elif d1 is not None:
            col = d1[0].index(f"eta_over_h0_{n}")
            m = d1[1][:, 0] >= GRILLI_T_START[n]
            ax.plot(d1[1][m, 0], d1[1][m, col], "ko", ms=2.5, mfc="none",
                    label="Grilli et al. 1994")
            e = cmp.get("grilli_gauges", {}).get(n)
            if e:
                ax.set_title(f"{n} (x - x_toe = {(gauges[n] - toe) / d:.2f} h0): peak "
                             f"{e['peak_model']:.3f} vs {e['peak_data']:.3f} "
                             f"({100 * e['peak_rel_err']:+.1f} %)", fontsize=8)
            lo = GRILLI_T_START[n] - 4.0
            ax.set_xlim(lo, lo + 14.0)
        ax.set_ylabel("eta / h0")
        ax.legend(fontsize=6, loc="upper left")
        ax.grid(alpha=0.3)
    axes[0].set_title(f"Grilli et al. (1994) shoaling, H/h0 = {a / d:.2f}; model time "
                      f"shifted by {shift:+.2f} to align the g0 peak", fontsize=8)
    axes[-1].set_xlabel("t sqrt(g/h0)")
    return fig


def gauges_figure(run):
    """The gauges against Goring's solitary wave (seed preset) or against Grilli et al. (1994)
    (grilli preset): [path of stem_gauges.png]."""
    if not run.has_history:
        return []
    seed = run.info.get("preset", "seed") == "seed"
    return [run.save(_seed_gauges(run) if seed else _grilli_gauges(run), "gauges")]


def snapshots(run):
    """Pressure p / (rho g d) at up to six snapshot times: [path of stem_snapshots.png]."""
    if not run.has_history:
        return []
    return snapshot_panels(run, float(run.info["d"]), "solitary wave: pressure")


FIGURES = (gauges_figure, snapshots)
