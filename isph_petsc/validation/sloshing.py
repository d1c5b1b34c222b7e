"""Sloshing against its references: for the seed preset the periodicity of the wall impacts on
p1 against the forcing period; for preset faltinsen the elevation eta at the record's gauge
against Faltinsen, Rognebakke, Lukovsky & Timokha (2000) (refdata.FALTINSEN) and against
linear potential-flow sloshing theory. The case's metrics and figures."""
import math

import numpy as np

from .. import refdata
from ..figures import snapshot_panels

SMOOTH_S = 0.05              # [s] running mean of p1 before impacts are timed (the raw signal
                             # carries particle-scale spikes of several rho g d in wet phases)
IMPACT_LEVEL = 0.5           # p1 / (rho g d) that marks a wall impact on the smoothed signal
RESAMPLE_DT = 0.002          # [s] common grid of the model and the record for the comparison
ACCEPT = 0.10                # issue 4: amplitude and phase within 10 %


def metrics(particles, history, *, preset, length, depth, a0, period, direction_x, gauge_x, rho0,
            g):
    """The run's checks from the probe history (the particles are not read), for a tank
    ``length`` [m] filled ``depth`` [m] deep swaying as X = direction_x a0 (1 - cos 2 pi t /
    period) (a0 [m], period [s]): the maximum of p1 / (rho0 g depth) and the volume change;
    seed preset the impact periodicity of p1 (impact_periodicity); preset faltinsen the gauge
    eta (gauge_x [m] from the left wall) against the record (faltinsen_comparison) and linear
    theory (linear_reference). rho0 [kg/m^3], g [m/s^2]."""
    t, p = history["time"], history["p1"] / (rho0 * g * depth)
    out = {"p1_max_over_rho_g_d": float(np.max(p)) if len(p) else 0.0,
           "volume_change_rel": float(history["volume"][-1] / history["volume"][0] - 1.0)}
    if preset != "faltinsen":   # its p1 (0.83 rho g d at rest) never dries: no impacts to time
        out.update(impact_periodicity(t, p, period))
    else:
        out.update(faltinsen_comparison(t, history["eta"], history["volume"], period))
        out.update(linear_reference(out, t, history["eta"], length, depth, a0, period, direction_x,
                                    g, gauge_x))
    return out


def smoothed(t, p, window=SMOOTH_S):
    """Running mean of p over ``window`` seconds (t [s], uniform samples: the fixed dt)."""
    t, p = np.asarray(t, float), np.asarray(p, float)
    if t.size < 3:
        return p.copy()
    n = max(1, int(round(window / float(np.median(np.diff(t))))))
    return np.convolve(p, np.ones(n) / n, mode="same")


def impact_periodicity(t, p, T0, level=IMPACT_LEVEL):
    """The wall impacts on the smoothed p1/(rho g d): each is timed at its arrival, the time the
    signal rises through the dry level (level/5) after a dry phase of at least T0/4, and counts
    if the signal then reaches ``level`` before it is dry again. The intervals after the first
    (start-up) one are compared with the forcing period T0 [s].

    The arrival, not the crossing of ``level`` itself: at coarse resolution the first peak of an
    impact is set by one or two particles and lands either side of ``level`` in runs that differ
    only by rounding (seed preset, ny 8 and 10, 1 and 2 ranks: in three of those four runs the
    third impact peaked at 0.41-0.48 and crossed ``level`` only with the run-up 0.25 s later,
    a 12-18 % interval error; the arrivals of all four give 1.6-4 %)."""
    t = np.asarray(t, float)
    p_smooth = smoothed(t, p)
    out = {}
    if t.size < 10:
        return out
    dry_level = 0.2 * level
    onsets, dry_since, rise = [], None, None
    for k in range(t.size):
        if p_smooth[k] < dry_level:
            dry_since = t[k] if dry_since is None else dry_since
            rise = None
            continue
        if rise is None:
            rise = t[k]                  # the first sample above the dry level: the arrival
        if p_smooth[k] >= level and dry_since is not None:
            if rise - dry_since >= 0.25 * T0:
                onsets.append(float(rise))
            dry_since = None
    out["p1_impact_times"] = onsets
    if len(onsets) >= 3:
        intervals = np.diff(onsets[1:])
        out["p1_impact_intervals"] = [float(v) for v in np.diff(onsets)]
        out["p1_impact_interval_mean"] = float(intervals.mean())
        out["p1_impact_interval_rel_err"] = float(intervals.mean() / T0 - 1.0)
        out["p1_impact_interval_max_rel_err"] = float(np.max(np.abs(intervals / T0 - 1.0)))
    out["p1_smoothed_max"] = float(p_smooth.max())
    return out


def _lag(t_grid, eta_data, t_model, eta_model, lags):
    """The lag (from ``lags``) that maximises the normalised cross-correlation
    C = sum a b / sqrt(sum a^2 sum b^2) of the model (eta_model at times t_model) shifted by
    it, a = eta_model(t + lag), with the record b = eta_data on the grid t_grid, and that C.
    Only the grid points where t + lag lies inside the model's record count."""
    best = (math.nan, -math.inf)
    for lag in lags:
        inside = (t_grid + lag >= t_model[0]) & (t_grid + lag <= t_model[-1])
        if np.count_nonzero(inside) < 10:
            continue
        a, b = np.interp(t_grid[inside] + lag, t_model, eta_model), eta_data[inside]
        norm = math.sqrt(float(np.dot(a, a) * np.dot(b, b)))
        correlation = float(np.dot(a, b)) / norm if norm > 0 else -math.inf
        if correlation > best[1]:
            best = (float(lag), correlation)
    return best


def linear_elevation(t, x, length, depth, a0, T0, direction_x, g=9.81, modes=60):
    """Linear potential-flow sloshing from rest (no damping): the free-surface elevation [m] at
    times t [s] at x [m] (from the left wall) of a tank length x depth [m] swaying as
    X(t) = direction_x a0 (1 - cos wt), w = 2 pi / T0 (a0 [m], T0 [s], g [m/s^2]).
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


def linear_reference(comparison, t, eta, length, depth, a0, T0, direction_x, g, gauge_x):
    """Linear theory (linear_elevation at the gauge, gauge_x [m] from the left wall) over the
    span the Faltinsen comparison used (m["eta_compared_span_s"]): its rms [m] against the
    record's and the model's, and its correlation with the model."""
    if "eta_compared_span_s" not in comparison:
        return {}
    t0, t1 = comparison["eta_compared_span_s"]
    t_grid = np.arange(t0, t1, RESAMPLE_DT)
    eta_linear = linear_elevation(t_grid, gauge_x, length, depth, a0, T0, direction_x, g)
    rms_lin = float(np.sqrt(np.mean(eta_linear * eta_linear)))
    eta_on_grid = np.interp(t_grid, np.asarray(t, float), np.asarray(eta, float))
    return {"eta_rms_linear_m": rms_lin,
            "eta_rms_ratio_linear_over_data": rms_lin / comparison["eta_rms_data_m"],
            "eta_rms_ratio_model_over_linear": comparison["eta_rms_model_m"] / rms_lin,
            "eta_correlation_model_linear": float(np.corrcoef(eta_on_grid, eta_linear)[0, 1])}


def faltinsen_comparison(t, eta, volume, T0):
    """faltinsen_metrics up to the first particle lost (volume below its initial value): fluid
    that left through a wall makes the rest of the record no result. t [s], eta [m], T0 [s]."""
    lost = np.flatnonzero(np.asarray(volume) < volume[0]) if len(volume) else []
    if len(lost) == 0:
        return faltinsen_metrics(t, eta, T0)
    n = max(int(lost[0]), 1)
    out = {"eta_compared_until_first_loss_s": float(t[n - 1])}
    out.update(faltinsen_metrics(t[:n], eta[:n], T0))
    return out


def faltinsen_metrics(t, eta, T0):
    """The elevation eta(t) [m] (t [s]) against Faltinsen et al. (2000), forcing period T0 [s].
    Both are interpolated linearly on a common grid (RESAMPLE_DT) over the span where both
    exist, [t_d0, min(t_d1, t[-1])], t[-1] being the last sample before the first non-finite
    eta, if any (eta_finite_until_s):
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
    record = refdata.load(refdata.FALTINSEN)
    if record is None or len(t) < 10:
        return out
    t_data, eta_data = record[1][:, 0], record[1][:, 1]
    bad = np.flatnonzero(~np.isfinite(eta))
    if bad.size:                       # a dry gauge or a blown-up run: the finite part only
        out["eta_nonfinite_samples"] = int(bad.size)
        out["eta_finite_until_s"] = float(t[bad[0]])
        t, eta = t[: bad[0]], eta[: bad[0]]
        if len(t) < 10:
            return out
    t1 = min(t_data[-1], t[-1])
    if t1 - t_data[0] < T0:
        return out
    t_grid = np.arange(t_data[0], t1, RESAMPLE_DT)
    eta_model_grid, eta_data_grid = np.interp(t_grid, t, eta), np.interp(t_grid, t_data, eta_data)
    rms = lambda a: float(np.sqrt(np.mean(a * a)))
    out["eta_compared_span_s"] = [float(t_grid[0]), float(t_grid[-1])]
    out["eta_rms_model_m"], out["eta_rms_data_m"] = rms(eta_model_grid), rms(eta_data_grid)
    out["eta_rms_ratio"] = rms(eta_model_grid) / rms(eta_data_grid)
    out["eta_mean_offset"] = float(np.mean(eta_model_grid - eta_data_grid))
    ratios, lags_per_period = [], []
    step = RESAMPLE_DT
    lags = np.arange(-0.5 * T0, 0.5 * T0 + 0.5 * step, step)
    for k in range(int(t1 / T0)):
        window = (t_grid >= k * T0) & (t_grid < (k + 1) * T0)
        if np.count_nonzero(window) < 10:
            continue
        ratios.append(float(np.ptp(eta_model_grid[window]) / np.ptp(eta_data_grid[window])))
        lags_per_period.append(_lag(t_grid[window], eta_data_grid[window], t, eta, lags)[0] / T0)
    if ratios:
        ratio_array = np.array(ratios)
        out["eta_range_ratio_per_period"] = ratios
        out["eta_range_ratio_mean"] = float(ratio_array.mean())
        out["eta_range_ratio_max_dev"] = float(np.max(np.abs(ratio_array - 1.0)))
        out["eta_phase_lag_T_per_period"] = lags_per_period
    lag, correlation = _lag(t_grid, eta_data_grid, t, eta, lags)
    out["eta_phase_lag_T"] = lag / T0
    out["eta_correlation"] = correlation
    out["eta_acceptance"] = {
        "amplitude_rms_within_10pct": bool(abs(out["eta_rms_ratio"] - 1.0) < ACCEPT),
        "phase_within_10pct_T": bool(abs(lag / T0) < ACCEPT)}
    return out


def _p1_panel(ax, run):
    """p1 / (rho g d) against t [s] with its still-water value (d - y1) / d, clipped to the
    0.5-99.5 % range when a blown-up run's spikes would hide the signal."""
    info = run.info
    d, y1 = float(info["depth"]), float(info["probe_p1"][1])
    p1 = run.probes["p1"][...] / (run.rho0 * run.g * d)
    ax.plot(run.time, p1, "b-", lw=0.6, label="ISPH_R p1")
    ax.axhline((d - y1) / d, color="0.5", ls="--", lw=1, label="still water (d - y1)/d")
    if np.isfinite(p1).any():      # spikes of a blown-up run would hide the signal: clip them
        lo, hi = np.nanpercentile(p1, [0.5, 99.5])
        pad = 0.2 * max(hi - lo, 0.1)
        if np.nanmin(p1) < lo - pad or np.nanmax(p1) > hi + pad:
            ax.set_ylim(lo - pad, hi + pad)
            ax.text(0.01, 0.03, "clipped to the 0.5-99.5 % range", transform=ax.transAxes,
                    fontsize=7, color="0.4")
    ax.set_ylabel("p1 / (rho g d)")
    ax.set_title(f"sloshing ({info.get('preset', 'seed')}, {info.get('frame', '')} frame): p1 "
                 f"on the left wall {y1:g} m above the bed, ny = {info.get('ny', '?')}",
                 fontsize=9)
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(alpha=0.3)


def _eta_panel(ax, run):
    """The gauge's eta [m] against t [s] with the Faltinsen record, the comparison's figures
    (faltinsen_comparison) and linear theory (linear_elevation), grey lines at the periods."""
    info, probes, t = run.info, run.probes, run.time
    d, T0 = float(info["depth"]), float(info["period"])
    eta = probes["eta"][...]
    x_gauge = float(info["probe_eta"][0])
    ax.plot(t, eta, "b-", lw=1.0, label=f"ISPH_R eta, {x_gauge:g} m from the left wall")
    record = refdata.load(refdata.FALTINSEN)
    if record is not None:
        ax.plot(record[1][:, 0], record[1][:, 1], "ko", ms=3, mfc="none",
                label="Faltinsen et al. (2000), digitised")
        comparison = faltinsen_comparison(t, eta, probes["volume"][...], T0)
        if "eta_compared_until_first_loss_s" in comparison:
            ax.axvline(comparison["eta_compared_until_first_loss_s"], color="r", ls=":", lw=1.2,
                       label="first fluid particle lost (comparison ends)")
        if "eta_rms_ratio" in comparison:
            span = comparison["eta_compared_span_s"]
            ax.set_title(f"rms ratio {comparison['eta_rms_ratio']:.3f}, range ratio per period "
                         f"(mean) {comparison['eta_range_ratio_mean']:.3f}, lag "
                         f"{comparison['eta_phase_lag_T']:+.3f} T0, correlation "
                         f"{comparison['eta_correlation']:.3f} (over {span[0]:.2f}"
                         f" - {span[1]:.2f} s)", fontsize=9)
        t_linear = np.linspace(0.0, t[-1], 2000)
        ax.plot(t_linear, linear_elevation(t_linear, x_gauge, info["length"], d, info["a0"], T0,
                                           info["direction"][0], run.g), color="0.45",
                ls="--", lw=0.9, label="linear potential theory (undamped)")
        limit = 1.5 * np.abs(record[1][:, 1]).max()
        if np.nanmax(np.abs(eta)) > limit:
            ax.set_ylim(-limit, limit)
    for k in range(1, int(t[-1] / T0) + 1):
        ax.axvline(k * T0, color="0.85", lw=0.8, zorder=-1)
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_ylabel("eta [m]")
    ax.legend(fontsize=8, loc="lower left")
    ax.grid(alpha=0.3)


def sloshing_figure(run):
    """p1 against its still-water value and, with a gauge (preset faltinsen), the elevation
    against the Faltinsen et al. (2000) record: [path of stem_sloshing.png]."""
    if not run.has_history:
        return []
    gauge = "eta" in run.probes
    fig, axes = run.plt.subplots(2 if gauge else 1, 1, figsize=(9, 6.5 if gauge else 3.6),
                                 squeeze=False, sharex=True)
    _p1_panel(axes[0, 0], run)
    if gauge:
        _eta_panel(axes[1, 0], run)
    axes[-1, 0].set_xlabel("t [s]  (grey lines: forcing periods)" if gauge else "t [s]")
    return [run.save(fig, "sloshing")]


def snapshots(run):
    """Pressure p / (rho g d) at up to six snapshot times, the axes on the tank's walls:
    [path of stem_snapshots.png]."""
    if not run.has_history:
        return []
    return snapshot_panels(run, float(run.info["depth"]),
                           f"sloshing ({run.info.get('preset', 'seed')}): pressure",
                           clip_to_walls=True)


FIGURES = (sloshing_figure, snapshots)
