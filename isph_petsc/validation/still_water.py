"""Still water against the hydrostatic pressure p = rho g (h - y) (the seed's Section 5 test):
the case's metrics and its pressure-profile figure."""
import numpy as np

from ..figures import probe_histories
from ..particles import FLUID


def hydrostatic_pressure(y, depth, rho0, g):
    """The analytic still-water pressure rho0 g (depth - y) [Pa] at heights y [m] above the bed
    of water ``depth`` [m] deep (rho0 [kg/m^3], g [m/s^2])."""
    return rho0 * g * (depth - y)


def metrics(particles, history=None, *, probe_index, depth, rho0, g, closed=False,
            droplet_gid=None):
    """The fluid's pressure against hydrostatics at the end of the run (the history is not
    read): at the probe (``probe_index(particles)``, the seed's Table 4 particle) p/(rho g)
    and its exact value [m], the probe's position [m], and over the fluid the max and rms of
    |p - p_exact| / (rho g depth). closed: a sealed tank, where p is fixed only up to a
    constant, compares with the mean difference removed; droplet_gid: a free particle above
    the water left out of the comparison."""
    fluid = particles.kind == FLUID
    if droplet_gid is not None:
        fluid &= particles.gid != droplet_gid
    i = probe_index(particles)
    dp = particles.p[fluid] - hydrostatic_pressure(particles.x[fluid, 1], depth, rho0, g)
    if closed:                     # sealed: the pressure is defined up to a constant
        dp -= dp.mean()
    error = np.abs(dp)
    return {"p_probe_over_rho_g": float(particles.p[i] / (rho0 * g)),
            "p_probe_exact_over_rho_g": float(depth - particles.x[i, 1]),
            "probe_position": [float(particles.x[i, 0]), float(particles.x[i, 1])],
            "p_error_max_rel": float(error.max() / (rho0 * g * depth)),
            "p_error_rms_rel": float(np.sqrt(np.mean(error ** 2)) / (rho0 * g * depth))}


def profile_figure(run):
    """The last state's fluid pressure p / (rho g h) against height y [m] with the hydrostatic
    line, and |p - p_exact| / (rho g h) against y: [path of stem_profile.png]."""
    x, p, kind, _ = run.last_state()
    depth = run.depth(x, kind)
    rho0, g = run.rho0, run.g
    fluid = kind == 0
    fig, ax = run.plt.subplots(1, 2, figsize=(9, 4))
    y = x[fluid, 1]
    p_exact = hydrostatic_pressure(y, depth, rho0, g)
    ax[0].plot(p[fluid] / (rho0 * g * depth), y, ".", ms=2, label="ISPH_R particles")
    y_line = np.linspace(0, depth, 50)
    ax[0].plot((depth - y_line) / depth, y_line, "r-", lw=1, label="p = rho g (h - y)")
    ax[0].set_xlabel("p / (rho g h)")
    ax[0].set_ylabel("y [m]")
    ax[0].legend(fontsize=8)
    error = np.abs(p[fluid] - p_exact) / (rho0 * g * depth)
    ax[1].semilogx(np.maximum(error, 1e-17), y, ".", ms=2)
    ax[1].set_xlabel("|p - p_exact| / (rho g h)")
    ax[1].set_title(f"max {error.max():.2e}")
    fig.suptitle("still water: hydrostatic pressure")
    return [run.save(fig, "profile")]


FIGURES = (profile_figure, probe_histories)
