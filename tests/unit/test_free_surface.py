"""Calibration of the free-surface detector (isph_r_method.md 4, 'calibration tests'): a
hydrostatic block (exactly the top row, on a lattice and with 10 % and 20 % jitter), a circular
patch (the outer ring, nothing inside) and a sloped surface, with fluid, wall and dummy
particles all in the sums so that walls never look like a surface."""
import numpy as np
import pytest

from isph_petsc.free_surface import DensityDetector, MixedDetector
from isph_petsc.geometry import assemble_scene_particles, fluid_block, rectangular_tank
from isph_petsc.kernels.gradients import summation_density
from isph_petsc.kernels.sph import KERNEL_IDS
from isph_petsc.particles import FLUID, ParticleSet
from isph_petsc.pressure_system import Numerics, neighbours

DX = 0.02
NUM = Numerics(h_factor=1.3)


def detect(ps, detector=None):
    nbr = neighbours(ps, NUM, DX)
    rho = np.zeros(len(ps))
    h = NUM.h(DX)
    summation_density(ps.x, ps.vol, 1000.0, nbr[0], nbr[1], h, KERNEL_IDS["cubic"], rho)
    return (detector or MixedDetector())(ps, nbr, rho, 1000.0, h, "cubic")


def tank_with_block(nx, ny, jitter, seed=3):
    fluid, top = fluid_block(DX, DX, nx, ny, DX, 1000.0, jitter=jitter,
                             rng=np.random.default_rng(seed), keep_top_row_height=True)
    tank = rectangular_tank((nx + 1) * DX, (ny + 8) * DX, DX)
    return assemble_scene_particles([fluid, tank]), top


@pytest.mark.parametrize("jitter", [0.0, 0.1, 0.2])
def test_hydrostatic_block_flags_exactly_the_top_row(jitter):
    ps, top = tank_with_block(30, 20, jitter)
    flags = detect(ps)[ps.kind == FLUID]
    assert np.array_equal(flags, top), (np.flatnonzero(flags != top), jitter)


def test_density_alone_flags_more_than_the_top_row():
    # why the auxiliary functions and the umbrella test exist: in a disordered (20 % jitter)
    # block the summation density alone at rho*/rho0 < 0.97 also flags interior particles
    # (about 130 of 600 here), each a spurious p = 0 inside the fluid
    ps, top = tank_with_block(30, 20, 0.2)
    flags = detect(ps, DensityDetector())[ps.kind == FLUID]
    assert (flags & ~top).sum() > 0.1 * top.size


def test_circular_patch_flags_the_outer_ring_only():
    R = 20 * DX
    g = np.arange(-25, 26) * DX
    X, Y = np.meshgrid(g, g)
    x = np.column_stack([X.ravel(), Y.ravel()])
    r = np.linalg.norm(x, axis=1)
    x, r = x[r <= R], r[r <= R]
    n = len(x)
    ps = ParticleSet(x=x, kind=np.full(n, FLUID, np.int8), vol=np.full(n, DX * DX),
                     gid=np.arange(n))
    flags = detect(ps)
    assert not flags[r < R - 1.5 * DX].any()          # no interior particle
    assert flags[r > R - 0.5 * DX].all()              # the outermost layer
    ang = np.degrees(np.arctan2(x[flags, 1], x[flags, 0]))
    hist, _ = np.histogram(ang, bins=36, range=(-180, 180))
    assert (hist > 0).all()                           # a closed surface, 10-degree sectors


@pytest.mark.parametrize("jitter", [0.0, 0.15])
def test_sloped_surface(jitter):
    # a lattice block under the line y = y0 + 0.3 (x - x0) inside a tank
    nx, ny = 40, 30
    fluid, _ = fluid_block(DX, DX, nx, ny, DX, 1000.0, jitter=jitter,
                           rng=np.random.default_rng(5))
    xs = fluid.x
    surf = 0.25 + 0.3 * (xs[:, 0] - 0.4)
    keep = xs[:, 1] <= surf
    fluid = fluid.take(np.flatnonzero(keep))
    tank = rectangular_tank((nx + 1) * DX, (ny + 8) * DX, DX)
    ps = assemble_scene_particles([fluid, tank])
    f = ps.kind == FLUID
    flags = detect(ps)[f]
    x = ps.x[f]
    depth = (0.25 + 0.3 * (x[:, 0] - 0.4) - x[:, 1]) * np.cos(np.arctan(0.3))   # normal depth
    assert not flags[depth > 2.0 * DX].any()
    # every particle within half a spacing of the surface line is flagged (a staircase column
    # top deeper than that, shadowed by its diagonal neighbour, may stay inner: its pressure is
    # then solved next to p = 0 neighbours)
    assert flags[depth < 0.5 * DX].all()
