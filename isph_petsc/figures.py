"""Figure helpers of `isph-petsc plot` that serve every case: the run a figure is drawn from
(FigureRun), the footer that names it (save_figure), and the figures any output file can have:
the pressure field of the last snapshot, snapshot panels and the probe histories. The figures
of one case against its references are in isph_petsc.validation.<case>."""
import json
import os
from functools import cached_property

import numpy as np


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


class FigureRun:
    """An open output file and where its figures go: what every figure function reads.

    f: the open h5py.File; plt: matplotlib.pyplot (headless); out_dir, stem: a figure called
    NAME is written to out_dir/stem_NAME.png. From /meta: case (the case's name, "?" if
    none), info (the case's facts), rho0 [kg/m^3] and g = |gravity_y| [m/s^2]."""

    def __init__(self, f, plt, out_dir, stem):
        self.f, self.plt, self.out_dir, self.stem = f, plt, out_dir, stem
        self.meta = dict(f["meta"].attrs)
        self.case = self.meta.get("case", "?")
        self.rho0 = float(self.meta.get("rho0", 1000.0))
        self.g = abs(json.loads(self.meta.get("gravity", "[0, -9.81]"))[1])
        self.info = json.loads(self.meta.get("info", "{}"))
        self.time_scale = float(self.meta.get("time_scale", 1.0))

    @property
    def probes(self):
        """The /probes group: one dataset per probe and "time" [s]."""
        return self.f["probes"]

    @cached_property
    def time(self):
        """The probes' sample times [s]."""
        return self.probes["time"][...]

    @property
    def has_history(self):
        """True when the probes hold more than one sample (a history worth drawing)."""
        return self.time.size > 1

    def last_state(self):
        """The particles of the last state (/particles): positions x [m] (n, 2), pressures
        p [Pa], kinds (0 fluid, 1 wall, 2 dummy) and the time t [s]."""
        P = self.f["particles"]
        return (P["position"][...], P["pressure"][...], P["kind"][...],
                float(P.attrs.get("time", 0.0)))

    def depth(self, x, kind):
        """The depth h [m] of the pressure scale rho g h: the case's info depth, else the
        height of the fluid (positions x [m], kinds), else 1."""
        return self.info.get("depth", np.ptp(x[kind == 0, 1]) if np.any(kind == 0) else 1.0)

    def save(self, fig, name, tight=True):
        """Writes ``fig`` (tight layout unless ``tight`` is False) as out_dir/stem_NAME.png with
        the run's footer, closes it and returns the path."""
        fn = os.path.join(self.out_dir, f"{self.stem}_{name}.png")
        if tight:
            fig.tight_layout()
        save_figure(fig, fn, self.f)
        self.plt.close(fig)
        return fn


def pressure_field(run):
    """The particles of the last state (/particles) coloured by p / (rho g h), h the case's
    info depth [m] (else the fluid's height): [path of stem_pressure.png]."""
    x, p, kind, t = run.last_state()
    depth = run.depth(x, kind)
    fig, ax = run.plt.subplots(figsize=(9, 4.2))
    fl = kind == 0
    sc = ax.scatter(x[fl, 0], x[fl, 1], c=p[fl] / (run.rho0 * run.g * depth), s=4,
                    cmap="viridis", linewidths=0)
    ax.scatter(x[kind == 1, 0], x[kind == 1, 1], s=3, c="k", label="wall")
    ax.scatter(x[kind == 2, 0], x[kind == 2, 1], s=2, c="0.7", label="dummy")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{run.case}: pressure p/(rho g h) at t = {t:.3f} s")
    fig.colorbar(sc, ax=ax, shrink=0.8)
    ax.legend(loc="upper right", fontsize=7, markerscale=3)
    return [run.save(fig, "pressure")]


def probe_histories(run):
    """Every probe against time t [s], one line each, when there is a history:
    [path of stem_probes.png], else []."""
    pr = run.probes
    names = [k for k in pr if k != "time"]
    if not (run.has_history and names):
        return []
    fig, ax = run.plt.subplots(figsize=(7, 3.5))
    for k in names:
        ax.plot(run.time, pr[k][...], label=k)
    ax.set_xlabel("t [s]")
    ax.legend()
    return [run.save(fig, "probes")]


def energy_budget(run):
    """The fluid's energy budget from /steps (isph_petsc.energy), as fractions of the run's
    energy scale (/meta energy_scale): above, E - E0 (mechanical energy), the work W done on
    the fluid (walls and frame) and what the scheme created, E - E0 + E_removed - W; below,
    each stage's running total. [path of stem_energy.png], or [] without energy columns."""
    steps = run.f.get("steps")
    if steps is None or "e_kinetic" not in steps or steps["time"].size < 2:
        return []
    col = {k: steps[k][...] for k in steps}
    scale = float(run.meta.get("energy_scale", 0.0)) or 1.0
    t = col["time"] / run.time_scale
    e = col["e_kinetic"] + col["e_potential"]
    e0 = e[0] - col["de_total"][0]
    work = np.cumsum(col["w_walls"] + col["w_frame"])
    removed = np.cumsum(col["e_removed"])
    fig, (top, bottom) = run.plt.subplots(2, 1, figsize=(7.5, 6), sharex=True)
    top.plot(t, (e - e0) / scale, label="E - E0")
    if np.any(work):
        top.plot(t, work / scale, label="W (walls, frame)")
    top.plot(t, (e - e0 + removed - work) / scale, "k", lw=1.5,
             label="created: E - E0 + E_removed - W")
    top.axhline(0.0, color="0.6", lw=0.6)
    top.set_ylabel("energy / scale")
    top.legend(fontsize=7)
    top.set_title(f"{run.case}: energy budget (scale {scale:.4g} J/m: "
                  f"{run.meta.get('energy_scale_from', '')})", fontsize=8)
    for name in ("de_pressure", "de_viscosity", "de_density", "de_shift", "de_wall_guard", "e_removed",
                 "w_walls", "w_frame"):
        if np.any(col[name]):
            bottom.plot(t, np.cumsum(col[name]) / scale, label=name)
    bottom.axhline(0.0, color="0.6", lw=0.6)
    bottom.set_ylabel("running total / scale")
    bottom.set_xlabel("t sqrt(g/L)" if run.time_scale != 1.0 else "t [s]")
    bottom.legend(fontsize=7, ncol=2)
    return [run.save(fig, "energy")]


def snapshot_panels(run, depth, title, n_panels=6, clip_to_walls=False):
    """Particles coloured by p / (rho g depth), depth [m], at up to n_panels snapshot times
    spread over the run (clip_to_walls: the axes show the walls' box only, so a few particles
    thrown far away do not shrink it): [path of stem_snapshots.png], [] with fewer than two
    snapshots."""
    f = run.f
    snaps = sorted(f["snapshots"], key=lambda k: f["snapshots"][k].attrs["time"])
    if len(snaps) < 2:
        return []
    pick = [snaps[int(round(i))] for i in np.linspace(0, len(snaps) - 1, min(n_panels, len(snaps)))]
    ncol = 2 if len(pick) > 3 else 1
    nrow = int(np.ceil(len(pick) / ncol))
    fig, axes = run.plt.subplots(nrow, ncol, figsize=(6.5 * ncol, 2.6 * nrow), squeeze=False)
    tscale = float(f["meta"].attrs.get("time_scale", 1.0))
    for ax, name in zip(axes.ravel(), pick):
        S = f["snapshots"][name]
        x, p, kind = S["position"][...], S["pressure"][...], S["kind"][...]
        fl = kind == 0
        sc = ax.scatter(x[fl, 0], x[fl, 1], c=p[fl] / (run.rho0 * run.g * depth), s=1.5,
                        cmap="jet", vmin=0.0, vmax=1.0, linewidths=0)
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
    return [run.save(fig, "snapshots", tight=False)]
