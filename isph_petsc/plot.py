"""PNG figures from an output file alone (matplotlib, headless)."""
import json
import os

import h5py
import numpy as np

from .config import ConfigError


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
        fig.savefig(fn, dpi=130)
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
            fig.savefig(fn, dpi=130)
            plt.close(fig)
            files.append(fn)
        pr = f["probes"]
        tt = pr["time"][...]
        names = [k for k in pr if k != "time"]
        if tt.size > 1 and names:
            fig, ax = plt.subplots(figsize=(7, 3.5))
            for k in names:
                ax.plot(tt, pr[k][...], label=k)
            ax.set_xlabel("t [s]")
            ax.legend()
            fn = os.path.join(out_dir, f"{stem}_probes.png")
            fig.tight_layout()
            fig.savefig(fn, dpi=130)
            plt.close(fig)
            files.append(fn)
    return files
