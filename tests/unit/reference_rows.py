"""Plain numpy definitions of the row kinds and Rankine radii that the numba pass
kernels/rankine.classify_and_radius computes (tests/unit/test_rankine.py compares the two)."""
import numpy as np

from isph_petsc.kernels import rankine
from isph_petsc.kernels.neighbours import nearest_mean_distance
from isph_petsc.kernels.sph import SUPPORT
from isph_petsc.particles import DUMMY, FLUID, WALL
from isph_petsc.pressure_system import MIN_FLUID_NEIGHBOURS_NEUMANN, R_CAP, R_FLOOR


def classify_rows(ps, nbr, h, waterline_dirichlet=False):
    """Row kind of each particle: dummies none, free-surface fluid Dirichlet, other fluid inner;
    wall particles Neumann, or Dirichlet when dry (no fluid within 2h) or, with
    waterline_dirichlet, at the water line (the nearest fluid particle within 2h is on the free
    surface), or an interpolation row
    when fewer than MIN_FLUID_NEIGHBOURS_NEUMANN fluid particles are near."""
    indptr, idx = nbr
    row_type = np.full(len(ps), rankine.INNER, np.int8)
    row_type[ps.kind == DUMMY] = rankine.NONE
    row_type[(ps.kind == FLUID) & ps.free_surface] = rankine.DIRICHLET
    walls = np.flatnonzero(ps.kind == WALL)
    if walls.size:
        src = np.repeat(np.arange(len(ps)), np.diff(indptr))
        near = (ps.kind[idx] == FLUID) & (np.linalg.norm(ps.x[idx] - ps.x[src], axis=1) < SUPPORT * h)
        nfluid = np.bincount(src[near], minlength=len(ps))[walls]
        # nearest fluid neighbour of each wall particle on the free surface: at the water line
        dist = np.where(near, np.linalg.norm(ps.x[idx] - ps.x[src], axis=1), np.inf)
        at_line = np.zeros(len(ps), bool)
        for w in walls:
            seg = slice(indptr[w], indptr[w + 1])
            if np.isfinite(dist[seg]).any():
                at_line[w] = ps.free_surface[idx[seg][np.argmin(dist[seg])]]
        if not waterline_dirichlet:
            at_line[:] = False
        row_type[walls] = np.where((nfluid == 0) | at_line[walls], rankine.DIRICHLET,
                             np.where(nfluid < MIN_FLUID_NEIGHBOURS_NEUMANN, rankine.INTERP, rankine.NEUMANN))
    return row_type


def rankine_radius(ps, nbr, numerics, dx):
    """The Rankine radii [m] of ``rankine.classify_and_radius``: R_i = r_factor * mean distance to the 6 nearest neighbours, clamped to
    [R_FLOOR dx, r_factor R_CAP dx] and to the distance to the nearest wall particle."""
    indptr, idx = nbr
    dbar = np.zeros(len(ps))
    nearest_mean_distance(ps.x, indptr, idx, 6, dbar)
    R = np.clip(numerics.r_factor * dbar, R_FLOOR * dx, numerics.r_factor * R_CAP * dx)
    src = np.repeat(np.arange(len(ps)), np.diff(indptr))
    wall = ps.kind[idx] == WALL
    if np.any(wall):
        d = np.linalg.norm(ps.x[idx[wall]] - ps.x[src[wall]], axis=1)
        dmin = np.full(len(ps), np.inf)
        np.minimum.at(dmin, src[wall], d)
        R = np.minimum(R, dmin)
    R[ps.kind != FLUID] = 0.0
    return R
