"""PNG figures from an output file alone (matplotlib, headless)."""
import json
import os

import h5py
import numpy as np

from .config import ConfigError


def save_figure(fig, fn, f):
    """Saves ``fig`` to ``fn`` with a footer naming the run it shows: the commit (and a dirty
    tree) and date from the output file's /meta provenance, so a figure names its source."""
    try:
        prov = json.loads(f["meta"].attrs.get("provenance", "{}"))
    except (TypeError, ValueError):
        prov = {}
    if prov:
        dirty = " (dirty)" if prov.get("dirty") else ""
        fig.text(0.995, 0.003, f"isph_petsc {str(prov.get('commit', 'unknown'))[:10]}{dirty} "
                 f"{str(prov.get('date', ''))[:10]}", ha="right", va="bottom", fontsize=6,
                 color="0.5")
    fig.savefig(fn, dpi=130)


def plot_file(path, out_dir=None):
    """Writes figures for the HDF5 output ``path`` and returns their paths: the particles of the
    last snapshot coloured by pressure, the pressure against depth with the analytic line when
    the case has one (still water), and probe histories when there is more than one sample."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    out_dir = out_dir or os.path.dirname(os.path.abspath(path))
    os.makedirs(out_dir, exist_ok=True)
    stem = os.path.splitext(os.path.basename(path))[0]
    files = []
    with h5py.File(path, "r") as f:
        if "particles" not in f:
            raise ConfigError("no /particles group: not an isph_petsc output file")
        meta = dict(f["meta"].attrs)
        case = meta.get("case", "?")
        rho0 = float(meta.get("rho0", 1000.0))
        g = abs(json.loads(meta.get("gravity", "[0, -9.81]"))[1])
        P = f["particles"]
        x, p, kind = P["position"][...], P["pressure"][...], P["kind"][...]
        t = float(P.attrs.get("time", 0.0))
        info = json.loads(meta.get("info", "{}"))
        depth = info.get("depth", np.ptp(x[kind == 0, 1]) if np.any(kind == 0) else 1.0)
        fig, ax = plt.subplots(figsize=(9, 4.2))
        fl = kind == 0
        sc = ax.scatter(x[fl, 0], x[fl, 1], c=p[fl] / (rho0 * g * depth), s=4, cmap="viridis",
                        linewidths=0)
        ax.scatter(x[kind == 1, 0], x[kind == 1, 1], s=3, c="k", label="wall")
        ax.scatter(x[kind == 2, 0], x[kind == 2, 1], s=2, c="0.7", label="dummy")
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(f"{case}: pressure p/(rho g h) at t = {t:.3f} s")
        fig.colorbar(sc, ax=ax, shrink=0.8)
        ax.legend(loc="upper right", fontsize=7, markerscale=3)
        fn = os.path.join(out_dir, f"{stem}_pressure.png")
        fig.tight_layout()
        save_figure(fig, fn, f)
        plt.close(fig)
        files.append(fn)
        if case == "still_water":
            fig, ax = plt.subplots(1, 2, figsize=(9, 4))
            y = x[fl, 1]
            pe = rho0 * g * (depth - y)
            ax[0].plot(p[fl] / (rho0 * g * depth), y, ".", ms=2, label="ISPH_R particles")
            yy = np.linspace(0, depth, 50)
            ax[0].plot((depth - yy) / depth, yy, "r-", lw=1, label="p = rho g (h - y)")
            ax[0].set_xlabel("p / (rho g h)")
            ax[0].set_ylabel("y [m]")
            ax[0].legend(fontsize=8)
            err = np.abs(p[fl] - pe) / (rho0 * g * depth)
            ax[1].semilogx(np.maximum(err, 1e-17), y, ".", ms=2)
            ax[1].set_xlabel("|p - p_exact| / (rho g h)")
            ax[1].set_title(f"max {err.max():.2e}")
            fig.suptitle("still water: hydrostatic pressure")
            fig.tight_layout()
            fn = os.path.join(out_dir, f"{stem}_profile.png")
            save_figure(fig, fn, f)
            plt.close(fig)
            files.append(fn)
        pr = f["probes"]
        tt = pr["time"][...]
        names = [k for k in pr if k != "time"]
        if case == "dam_break" and tt.size > 1:
            files += _dam_break_figures(f, meta, info, rho0, g, out_dir, stem, plt)
        elif case == "sloshing" and tt.size > 1:
            files += _sloshing_figures(f, info, rho0, g, out_dir, stem, plt)
        elif case == "solitary_wave" and tt.size > 1:
            from .plot_waves import solitary_figures
            files += solitary_figures(f, info, rho0, g, out_dir, stem, plt)
            files += _snapshot_panels(f, rho0, g, float(info["d"]), out_dir, stem, plt,
                                      "solitary wave: pressure")
        elif tt.size > 1 and names:
            fig, ax = plt.subplots(figsize=(7, 3.5))
            for k in names:
                ax.plot(tt, pr[k][...], label=k)
            ax.set_xlabel("t [s]")
            ax.legend()
            fn = os.path.join(out_dir, f"{stem}_probes.png")
            fig.tight_layout()
            save_figure(fig, fn, f)
            plt.close(fig)
            files.append(fn)
    return files


def _snapshot_panels(f, rho0, g, depth, out_dir, stem, plt, title, n_panels=6, clip_to_walls=False):
    """Particles coloured by pressure at up to n_panels snapshot times (clip_to_walls: the
    axes show the walls' box only, so a few particles thrown far away do not shrink it)."""
    snaps = sorted(f["snapshots"], key=lambda k: f["snapshots"][k].attrs["time"])
    if len(snaps) < 2:
        return []
    pick = [snaps[int(round(i))] for i in np.linspace(0, len(snaps) - 1, min(n_panels, len(snaps)))]
    ncol = 2 if len(pick) > 3 else 1
    nrow = int(np.ceil(len(pick) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(6.5 * ncol, 2.6 * nrow), squeeze=False)
    tscale = float(f["meta"].attrs.get("time_scale", 1.0))
    for ax, name in zip(axes.ravel(), pick):
        S = f["snapshots"][name]
        x, p, kind = S["position"][...], S["pressure"][...], S["kind"][...]
        fl = kind == 0
        sc = ax.scatter(x[fl, 0], x[fl, 1], c=p[fl] / (rho0 * g * depth), s=1.5, cmap="jet",
                        vmin=0.0, vmax=1.0, linewidths=0)
        ax.scatter(x[kind == 1, 0], x[kind == 1, 1], s=0.8, c="k")
        if clip_to_walls and np.any(kind == 1):
            xw = x[kind == 1]
            pad = 0.03 * np.ptp(xw[:, 0])
            ax.set_xlim(xw[:, 0].min() - pad, xw[:, 0].max() + pad)
            ax.set_ylim(xw[:, 1].min() - pad, xw[:, 1].max() + pad)
        t = float(S.attrs["time"])
        ax.set_title(f"t = {t:.3f} s  (t sqrt(g/h) = {t / tscale:.2f})", fontsize=9)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
    for ax in axes.ravel()[len(pick):]:
        ax.axis("off")
    fig.colorbar(sc, ax=axes.ravel().tolist(), shrink=0.8, label="p / (rho g h)")
    fig.suptitle(title)
    fn = os.path.join(out_dir, f"{stem}_snapshots.png")
    save_figure(fig, fn, f)
    plt.close(fig)
    return [fn]


def _dam_break_figures(f, meta, info, rho0, g, out_dir, stem, plt):
    from . import refdata
    files = []
    h, l = float(info["h"]), float(info["l"])
    pr = f["probes"]
    t = pr["time"][...]
    ts = t / np.sqrt(h / g)
    preset = info.get("preset")
    # wall pressure against the record
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    for k in pr:
        if k in ("time", "front", "column_height", "volume"):
            continue
        pk = pr[k][...] / (rho0 * g * h)
        ax.plot(ts, pk, lw=0.6, alpha=0.6, label=f"ISPH_R {k}")
        if ts.size > 10:
            # the same running mean over 0.1 in t sqrt(g/h) one would apply to the record
            w = max(1, int(round(0.1 / max(np.median(np.diff(ts)), 1e-12))))
            ax.plot(ts, np.convolve(pk, np.ones(w) / w, mode="same"), lw=1.4,
                    label=f"{k}, running mean over 0.1")
    d = refdata.load(refdata.BUCHNER)
    if d is not None and preset == "b":
        ax.plot(d[1][:, 0], d[1][:, 1], "ko", ms=3, mfc="none", label="Buchner (2002) record")
    ax.set_xlabel("t sqrt(g/h)")
    ax.set_ylabel("p / (rho g h)")
    ax.set_xlim(0, max(ts.max(), 1e-9))
    ax.axvspan(3.5, 5.5, color="0.92", zorder=-1, label="plateau window")
    ax.legend(fontsize=8)
    ax.set_title(f"dam break ({preset}): wall pressure, {info.get('resolution', '')}")
    fig.tight_layout()
    fn = os.path.join(out_dir, f"{stem}_pressure_probe.png")
    save_figure(fig, fn, f)
    plt.close(fig)
    files.append(fn)
    # surge front and residual column (Martin & Moyce scaling)
    T = t * np.sqrt(2 * g / l)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    ax[0].plot(T, pr["front"][...] / l, "b-", lw=1.2, label="ISPH_R front")
    d = refdata.load(refdata.MARTIN_MOYCE)
    if d is not None and preset == "a":
        shift = float(info.get("front_shift_T", 0.0))
        ax[0].plot(T + shift, pr["front"][...] / l, "c--", lw=1,
                   label=f"ISPH_R shifted by {shift:g} in T")
        ax[0].plot(d[1][:, 0], d[1][:, 1], "ko", ms=4, mfc="none", label="Martin & Moyce (1952)")
        ax[0].set_xlim(0, max(T.max() + shift, 3.5))
        ax[0].set_ylim(0, 1.3 * float(np.nanmax(pr["front"][...] / l)))
    ax[0].set_xlabel("T = t sqrt(2g/l)")
    ax[0].set_ylabel("Z = x / l")
    ax[1].plot(T, pr["column_height"][...] / l, "b-", lw=1.2, label="ISPH_R residual column")
    ax[1].set_xlabel("T = t sqrt(2g/l)")
    ax[1].set_ylabel("H / l")
    for a in ax:
        a.legend(fontsize=8)
        a.grid(alpha=0.3)
    fig.suptitle(f"dam break ({preset}): surge front and column height")
    fig.tight_layout()
    fn = os.path.join(out_dir, f"{stem}_front.png")
    save_figure(fig, fn, f)
    plt.close(fig)
    files.append(fn)
    files += _snapshot_panels(f, rho0, g, h, out_dir, stem, plt, f"dam break ({preset}): pressure")
    return files


def _sloshing_figures(f, info, rho0, g, out_dir, stem, plt):
    """p1 against its still-water value and, with a gauge (preset faltinsen), the elevation
    against the Faltinsen et al. (2000) record with the case's comparison figures."""
    from . import refdata
    from .cases.sloshing import FALTINSEN_DATA, faltinsen_comparison, linear_elevation
    pr = f["probes"]
    t = pr["time"][...]
    d = float(info["depth"])
    T0 = float(info["period"])
    y1 = float(info["probe_p1"][1])
    preset = info.get("preset", "seed")
    gauge = "eta" in pr
    fig, axes = plt.subplots(2 if gauge else 1, 1, figsize=(9, 6.5 if gauge else 3.6),
                             squeeze=False, sharex=True)
    ax = axes[0, 0]
    p1 = pr["p1"][...] / (rho0 * g * d)
    ax.plot(t, p1, "b-", lw=0.6, label="ISPH_R p1")
    ax.axhline((d - y1) / d, color="0.5", ls="--", lw=1, label="still water (d - y1)/d")
    if np.isfinite(p1).any():      # spikes of a blown-up run would hide the signal: clip them
        lo, hi = np.nanpercentile(p1, [0.5, 99.5])
        pad = 0.2 * max(hi - lo, 0.1)
        if np.nanmin(p1) < lo - pad or np.nanmax(p1) > hi + pad:
            ax.set_ylim(lo - pad, hi + pad)
            ax.text(0.01, 0.03, "clipped to the 0.5-99.5 % range", transform=ax.transAxes,
                    fontsize=7, color="0.4")
    ax.set_ylabel("p1 / (rho g d)")
    ax.set_title(f"sloshing ({preset}, {info.get('frame', '')} frame): p1 on the left wall "
                 f"{y1:g} m above the bed, ny = {info.get('ny', '?')}", fontsize=9)
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(alpha=0.3)
    if gauge:
        ax = axes[1, 0]
        eta = pr["eta"][...]
        x_g = float(info["probe_eta"][0])
        ax.plot(t, eta, "b-", lw=1.0, label=f"ISPH_R eta, {x_g:g} m from the left wall")
        ref = refdata.load(FALTINSEN_DATA)
        if ref is not None:
            ax.plot(ref[1][:, 0], ref[1][:, 1], "ko", ms=3, mfc="none",
                    label="Faltinsen et al. (2000), digitised")
            m = faltinsen_comparison(t, eta, pr["volume"][...], T0)
            if "eta_compared_until_first_loss_s" in m:
                ax.axvline(m["eta_compared_until_first_loss_s"], color="r", ls=":", lw=1.2,
                           label="first fluid particle lost (comparison ends)")
            if "eta_rms_ratio" in m:
                ax.set_title(f"rms ratio {m['eta_rms_ratio']:.3f}, range ratio per period "
                             f"(mean) {m['eta_range_ratio_mean']:.3f}, lag "
                             f"{m['eta_phase_lag_T']:+.3f} T0, correlation "
                             f"{m['eta_correlation']:.3f} (over {m['eta_compared_span_s'][0]:.2f}"
                             f" - {m['eta_compared_span_s'][1]:.2f} s)", fontsize=9)
            tl = np.linspace(0.0, t[-1], 2000)
            ax.plot(tl, linear_elevation(tl, x_g, info["length"], d, info["a0"], T0,
                                         info["direction"][0], g), color="0.45", ls="--",
                    lw=0.9, label="linear potential theory (undamped)")
            lim = 1.5 * np.abs(ref[1][:, 1]).max()
            if np.nanmax(np.abs(eta)) > lim:
                ax.set_ylim(-lim, lim)
        for k in range(1, int(t[-1] / T0) + 1):
            ax.axvline(k * T0, color="0.85", lw=0.8, zorder=-1)
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_ylabel("eta [m]")
        ax.legend(fontsize=8, loc="lower left")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]  (grey lines: forcing periods)" if gauge else "t [s]")
    fig.tight_layout()
    fn = os.path.join(out_dir, f"{stem}_sloshing.png")
    save_figure(fig, fn, f)
    plt.close(fig)
    files = [fn]
    files += _snapshot_panels(f, rho0, g, d, out_dir, stem, plt, f"sloshing ({preset}): pressure",
                              clip_to_walls=True)
    return files
