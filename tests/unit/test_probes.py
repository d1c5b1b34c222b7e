"""Wave gauge (probes.WaveGauge, kernels.probes.surface_height) on synthetic particle sets whose
surface is known exactly.

Tolerances. Each particle stands for a dx-by-dx cell, so the exact surface of a set is the top
of its top cells. Where the cells end exactly on the surface (a flat lattice, or columns shifted
so that each one ends on a sloped line), the kernel sum of a fluid half-space is 1/2 on its face
by the kernel's symmetry and the only error is the lattice sum against the integral: measured
below 0.015 dx for both kernels and h/dx = 1 ... 2, tested at 0.05 dx. A plain lattice cut by a
sloped line (keep y_j < s(x_j)) is a staircase whose top cells end anywhere within dx/2 of the
line; the gauge must then be within dx/2 of it (measured 0.41 dx at worst)."""
import math

import numpy as np
import pytest

from isph_petsc.kernels.neighbours import neighbour_csr
from isph_petsc.kernels.probes import surface_height
from isph_petsc.kernels.sph import KERNEL_IDS
from isph_petsc.motion import Sway
from isph_petsc.particles import FLUID, ParticleSet
from isph_petsc.probes import WaveGauge
from isph_petsc.stages.checks import ProbeContext

DX = 0.02


def lattice(nx, ny, dx=DX):
    """Cell centres ((i + 1/2) dx, (j + 1/2) dx): the cells fill [0, nx dx] x [0, ny dx]."""
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    return np.column_stack([(i.ravel() + 0.5) * dx, (j.ravel() + 0.5) * dx])


def height(x, px, kernel="cubic", h_factor=1.3, dx=DX):
    use = np.ones(len(x), bool)
    return surface_height(px, x, np.full(len(x), dx * dx), use, h_factor * dx, KERNEL_IDS[kernel],
                          0.25 * dx, 1e-9 * dx)


def context(x, dx=DX, time=0.0, kernel="cubic", h_factor=1.3):
    n = len(x)
    ps = ParticleSet(x=x, kind=np.full(n, FLUID, np.int8), vol=np.full(n, dx * dx),
                     gid=np.arange(n))
    h = h_factor * dx
    return ProbeContext(ps, neighbour_csr(ps.x, 2 * h), h, KERNEL_IDS[kernel], dx, time)


GAUGES = np.linspace(10 * DX, 30 * DX, 41)      # away from the block's sides (> 2h)


@pytest.mark.parametrize("kernel", ["cubic", "wendland"])
@pytest.mark.parametrize("h_factor", [1.0, 1.3, 2.0])
def test_flat_surface(kernel, h_factor):
    x = lattice(40, 20)                      # surface at 20 dx = 0.4 m
    err = [height(x, px, kernel, h_factor) - 20 * DX for px in GAUGES]
    assert np.max(np.abs(err)) < 0.05 * DX


@pytest.mark.parametrize("kernel", ["cubic", "wendland"])
@pytest.mark.parametrize("slope", [0.1, 0.3, 0.5])
def test_sloped_surface_columns_ending_on_the_line(kernel, slope):
    s = lambda xx: 0.2 + slope * (xx - 0.4)
    xc = (np.arange(40) + 0.5) * DX
    x = np.array([(c, s(c) - (k + 0.5) * DX) for c in xc for k in range(int(s(c) / DX) - 1)])
    err = [height(x, px, kernel) - s(px) for px in GAUGES]
    assert np.max(np.abs(err)) < 0.05 * DX


@pytest.mark.parametrize("slope", [0.1, 0.3, 0.5])
@pytest.mark.parametrize("y0", [0.2, 0.2137])
def test_sloped_surface_staircase(slope, y0):
    s = lambda xx: y0 + slope * (xx - 0.4)
    x = lattice(40, 40)
    x = x[x[:, 1] < s(x[:, 0])]
    err = [height(x, px) - s(px) for px in GAUGES]
    assert np.max(np.abs(err)) < 0.5 * DX


def test_dry_line_is_nan():
    x = lattice(10, 10)                      # cells in [0, 0.2] x [0, 0.2]
    assert math.isnan(height(x, 0.2 + 2.6 * DX + 1e-9))       # beyond 2h: no particle near
    assert math.isnan(surface_height(0.1, x, np.full(len(x), DX * DX), np.zeros(len(x), bool),
                                     1.3 * DX, 0, 0.25 * DX, 1e-9 * DX))


def test_gauge_ignores_detached_drops_and_returns_eta():
    x = lattice(40, 20)
    drop = np.array([[0.4, 0.55], [0.4 + DX, 0.55]])          # spray 7 dx above the surface
    ctx = context(np.vstack([x, drop]))
    assert not ctx.body[-2:].any()
    eta = WaveGauge(0.4, 0.35)(ctx)
    assert eta == pytest.approx(0.05, abs=0.05 * DX)
    # a detached blob thick enough to carry phi above 1/2 would read as the surface if every
    # fluid particle counted; the main body keeps the gauge on the bulk
    blob = lattice(6, 4) + np.array([0.34, 0.55])
    ctx = context(np.vstack([x, blob]))
    assert WaveGauge(0.4, 0.35)(ctx) == pytest.approx(0.05, abs=0.05 * DX)
    assert height(np.vstack([x, blob]), 0.4) > 0.6


def test_gauge_moves_with_its_law():
    # a block whose surface steps from 0.3 m (x < 0.4) to 0.4 m (x > 0.4); the gauge at
    # x0 = 0.3 with the law X = a0 (1 - cos wt) reads the high part once X(t) > 0.1 + 2h
    x = lattice(40, 20)
    x = x[(x[:, 0] > 0.4) | (x[:, 1] < 0.3)]
    law = Sway(0.1, 2.0)                    # X(1 s) = 0.2 m
    g = WaveGauge(0.3, 0.3, law)
    assert g(context(x, time=0.0)) == pytest.approx(0.0, abs=0.05 * DX)
    assert g(context(x, time=1.0)) == pytest.approx(0.1, abs=0.05 * DX)


def test_smoothed_arrival_ignores_a_one_step_spike():
    """The wall-pressure arrival's sensitivity figure: a single step over the level (the
    old defaults' +0.15 t* at 40x80, design findings, eleventh pass) crosses raw but not on
    the running mean over IMPACT_SMOOTH, while a monotone rise at the Buchner record's rate
    (0.29 rho g h in 0.09 t*) crosses within half the window of its raw crossing (a centred
    mean of a monotone signal is at least its value half a window earlier)."""
    from isph_petsc.validation.dam_break import IMPACT_SMOOTH, impact_time, running_mean
    t = np.arange(0.0, 4.0, 0.008)
    rise = np.clip((t - 2.72) / 0.09 * 0.29, 0.0, 0.6)
    spiked = rise.copy()
    spiked[np.argmin(abs(t - 2.6))] = 0.4
    assert impact_time(t, spiked) == pytest.approx(2.6, abs=0.005)
    smoothed = impact_time(t, running_mean(t, spiked, IMPACT_SMOOTH))
    assert smoothed == pytest.approx(impact_time(t, rise), abs=IMPACT_SMOOTH / 2)
    assert smoothed > 2.75
