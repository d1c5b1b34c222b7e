"""Geometry builders: fluid blocks and rectangular tanks (one wall row plus dummy layers).

Conventions (isph_r_method.md 3 and 7): the wall row lies on the boundary with spacing dx, the
tank's inner bottom-left corner is at (0, 0), normals point out of the fluid into the wall, and
each dummy is the image x_w + k dx n_face of a parent wall particle. At a corner the wall
particle gets the bisector normal for its own Neumann row and keeps both face normals; the
dummies of the corner block (k1 dx, k2 dx outside both faces) take the corner as parent and are
extrapolated with the full gradient from both faces' Neumann data.
"""
import math

import numpy as np

from .particles import DUMMY, FLUID, WALL, ParticleSet


def lattice_count(length, dx, what):
    """Number of spacings dx in length, which must be a whole number to within 1e-6."""
    n = length / dx
    k = int(round(n))
    if k < 1 or abs(n - k) > 1e-6 * max(1.0, n):
        raise ValueError(f"{what} = {length:g} m is not a whole number of particle spacings "
                         f"dx = {dx:g} m ({n:.4f}); choose dx so that it divides {length:g}")
    return k


def fluid_block(x0, y0, nx, ny, dx, rho0, jitter=0.0, rng=None, keep_top_row_height=False):
    """nx * ny fluid particles at (x0 + i dx, y0 + j dx), each of volume dx^2 (mass rho0 dx^2).

    jitter > 0 moves each coordinate by a uniform random amount in [-jitter, jitter] * dx (a
    disordered cloud for testing); keep_top_row_height leaves the top row's y unchanged so a
    free surface stays flat."""
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    x = np.column_stack([x0 + i.ravel() * dx, y0 + j.ravel() * dx])
    if jitter > 0.0:
        rng = rng or np.random.default_rng(0)
        d = rng.uniform(-jitter, jitter, size=x.shape) * dx
        if keep_top_row_height:
            d[j.ravel() == ny - 1, 1] = 0.0
        x = x + d
    n = x.shape[0]
    top = (j.ravel() == ny - 1)
    ps = ParticleSet(x=x, kind=np.full(n, FLUID, np.int8), vol=np.full(n, dx * dx),
                     gid=np.zeros(n, np.int64), rho=np.full(n, rho0))
    return ps, top


def rectangular_tank(length, height, dx, n_dummy=3, rho0=1000.0, exact=True, closed=False):
    """Rectangular tank, inner corner at (0, 0): bottom wall row y = 0 for x in [0, length],
    side rows x = 0 and x = length for y in (0, height], n_dummy dummy layers outside; with
    closed=True a roof row y = height as well (its two corners like the bottom ones). With
    exact=False the length and height need not be whole multiples of dx: the wall
    rows take the nearest whole number of spacings (each within half a spacing of dx; e.g. the
    seed's tank of 5.366 h). Returns a ParticleSet of WALL then DUMMY particles."""
    if exact:
        nxw = lattice_count(length, dx, "tank length")
        nyw = lattice_count(height, dx, "tank height")
    else:
        nxw = max(1, int(round(length / dx)))
        nyw = max(1, int(round(height / dx)))
    sx, sy = length / nxw, height / nyw
    walls = []       # (x, y, nx, ny, face_a, face_b)
    left, right, down = (-1.0, 0.0), (1.0, 0.0), (0.0, -1.0)
    s = 1.0 / math.sqrt(2.0)
    for i in range(nxw + 1):
        if i == 0:
            walls.append((0.0, 0.0, (-s, -s), left, down))
        elif i == nxw:
            walls.append((length, 0.0, (s, -s), right, down))
        else:
            walls.append((i * sx, 0.0, down, down, down))
    up = (0.0, 1.0)
    for j in range(1, nyw + 1):
        if closed and j == nyw:
            walls.append((0.0, j * sy, (-s, s), left, up))
            walls.append((length, j * sy, (s, s), right, up))
            continue
        walls.append((0.0, j * sy, left, left, left))
        walls.append((length, j * sy, right, right, right))
    if closed:
        for i in range(1, nxw):
            walls.append((i * sx, height, up, up, up))
    nw = len(walls)
    xw = np.array([[w[0], w[1]] for w in walls])
    normal = np.array([w[2] for w in walls])
    faces = np.array([[w[3], w[4]] for w in walls])
    xd, par, off = [], [], []
    for w, (x, y, _, fa, fb) in enumerate(walls):
        if fa == fb:
            for k in range(1, n_dummy + 1):
                o = (k * dx * fa[0], k * dx * fa[1])
                xd.append((x + o[0], y + o[1])); par.append(w); off.append(o)
        else:  # corner: the two face rows and the block between them
            for k1 in range(0, n_dummy + 1):
                for k2 in range(0, n_dummy + 1):
                    if k1 == 0 and k2 == 0:
                        continue
                    o = (k1 * dx * fa[0] + k2 * dx * fb[0], k1 * dx * fa[1] + k2 * dx * fb[1])
                    xd.append((x + o[0], y + o[1])); par.append(w); off.append(o)
    nd = len(xd)
    n = nw + nd
    kind = np.concatenate([np.full(nw, WALL, np.int8), np.full(nd, DUMMY, np.int8)])
    normal_all = np.zeros((n, 2)); normal_all[:nw] = normal
    faces_all = np.zeros((n, 2, 2)); faces_all[:nw] = faces
    parent = np.full(n, -1, np.int64); parent[nw:] = par
    offset = np.zeros((n, 2)); offset[nw:] = off
    return ParticleSet(x=np.vstack([xw, np.array(xd)]), kind=kind, vol=np.full(n, dx * dx),
                       gid=np.zeros(n, np.int64), rho=np.full(n, rho0), normal=normal_all,
                       face_normals=faces_all, parent=parent, offset=offset)


def assemble_scene_particles(parts):
    """Concatenates builder outputs and numbers the global ids 0..n-1 in that order."""
    ps = ParticleSet.concat(parts)
    ps.gid[:] = np.arange(len(ps))
    return ps
