"""Figures of the solitary-wave case from its HDF5 output: gauges against the Boussinesq
solitary wave (seed preset) or against Grilli et al. (1994) (grilli preset), and p1 on the
slope. Called by plot.plot_file."""
import math
import os

import numpy as np

from .plot import save_figure


def solitary_figures(f, info, rho0, g, out_dir, stem, plt):
    from .cases.solitary_wave import GRILLI_T_START
    from . import refdata
    pr = f["probes"]
    t = pr["time"][...]
    a, d = float(info["a"]), float(info["d"])
    k, c = float(info["piston_k"]), float(info["celerity"])
    lam = 3.8 / k
    gauges = info["gauges"]
    toe = float(info["toe"])
    files = []
    preset = info.get("preset", "seed")
    if preset == "seed":
        flat = [n for n, x in gauges.items() if x < toe and n in pr]
        fig, axes = plt.subplots(len(flat) + 1, 1, figsize=(9, 2.4 * (len(flat) + 1)),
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
        ax.plot(t, pr["p1"][...] / (rho0 * g * d), "b-", lw=0.7,
                label=f"p1 on the slope, {info['probe_p1'][1]:g} m above the bed")
        ax.set_ylabel("p1 / (rho g d)")
        ax.set_xlabel("t [s]")
        ax.legend(fontsize=7, loc="upper left")
        ax.grid(alpha=0.3)
        fig.suptitle(f"solitary wave a/d = {a / d:.2f}, ny = {info.get('ny')}", fontsize=10)
        fig.tight_layout()
        fn = os.path.join(out_dir, f"{stem}_gauges.png")
        save_figure(fig, fn, f)
        plt.close(fig)
        files.append(fn)
    else:
        from .cases.solitary_wave import solitary_metrics
        from .motion import GoringPiston
        hist = {n: pr[n][...] for n in pr}
        # the case's own metrics: the same incident-wave window and time shift as the summary
        cmp = solitary_metrics(hist, "grilli", a, d, GoringPiston(a, d, g), gauges, toe, g, rho0)
        shift = cmp.get("grilli_time_shift_t_star", 0.0)
        ts = t / math.sqrt(d / g) + shift
        d0 = refdata.load("grilli1994_solitary_shoaling_1to35_gauge0.csv")
        d1 = refdata.load("grilli1994_solitary_shoaling_1to35_gauges1to9.csv")
        names = ["g0"] + list(GRILLI_T_START)
        fig, axes = plt.subplots(len(names), 1, figsize=(8, 1.9 * len(names)), sharex=False)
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
        fig.tight_layout()
        fn = os.path.join(out_dir, f"{stem}_gauges.png")
        save_figure(fig, fn, f)
        plt.close(fig)
        files.append(fn)
    return files
