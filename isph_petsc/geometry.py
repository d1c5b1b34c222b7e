"""Geometry builders: fluid blocks and rectangular tanks (one wall row plus dummy layers).
Walls along any polyline (slope beaches, shelves and other straight-segment walls) are built
by polyline_walls.polygon_walls.

Conventions (isph_r_method.md 3 and 7): the wall row lies on the boundary with spacing dx, the
tank's inner bottom-left corner is at (0, 0), normals point out of the fluid into the wall, and
each dummy is the image x_w + k dx n_face of a parent wall particle. At a corner the wall
particle gets the bisector normal for its own Neumann row and keeps both face normals; the
dummies of the corner block (k1 dx, k2 dx outside both faces) take the corner as parent and are
extrapolated with the full gradient from both faces' Neumann data.
"""
import math
from typing import NamedTuple, Optional

import numpy as np

from .particles import FLUID, ParticleSet
from .polyline_walls import wall_particle_set


WHOLE_TOL = 1e-6     # relative: length/dx within this of a whole number k counts as k spacings


def _nearest_count(length, dx):
    """(length/dx, the nearest whole number of spacings at least 1, whether it is whole)."""
    n = length / dx
    k = max(1, int(round(n)))
    return n, k, abs(n - k) <= WHOLE_TOL * max(1.0, n)


def lattice_count(length, dx, what):
    """Number of spacings dx in length, which must be a whole number (at least 1) to within
    1e-6 relative; ValueError naming ``what`` otherwise. For builders that need exactness
    (rectangular_tank with exact=True); a case filling a length with fluid uses lattice_fill."""
    n, k, whole = _nearest_count(length, dx)
    if not whole:
        raise ValueError(f"{what} = {length:g} m is not a whole number of particle spacings "
                         f"dx = {dx:g} m ({n:.4f}); choose dx so that it divides {length:g}")
    return k


class LatticeFill(NamedTuple):
    """What lattice_fill chose: the whole number of spacings, the length filled [m] and the
    warning for the user (None when the requested length was whole)."""
    count: int                 # whole number of spacings dx, at least 1
    length: float              # the length filled: count dx, or the requested one when whole
    warning: Optional[str]     # None when the requested length was whole, else the message


def lattice_fill(length, dx, option, result, unit="particles"):
    """Fills ``length`` with the nearest whole number of spacings dx (at least 1) instead of
    refusing a length that is not a whole number of them: the particles stay on the dx
    lattice with volume dx^2, so the size really filled is count dx.

    Returns LatticeFill(count, length, warning). When the requested length is a whole number
    of spacings to within 1e-6 relative, length is the requested length itself (not count dx,
    which may differ in the last bit: such runs stay bitwise what they were) and warning is
    None; otherwise length = count dx and warning is one line for the user, e.g.
      warning: --l 1 m is not a whole number of spacings dx = 0.03 m (33.33); filled with 33
      particles: the column is 0.99 m wide (-1.0 %)
    option names the input ("--l"), result describes the size filled with {} for its value
    in m ("the column is {} m wide"), unit what count counts ("particles", "spacings").
    Checking the count (too few particles, a column taller than its tank) is the caller's."""
    n, k, whole = _nearest_count(length, dx)
    if whole:
        return LatticeFill(k, length, None)
    actual = k * dx
    digits = 2                  # enough digits to show that n is not k
    while digits < 8 and f"{n:.{digits}f}" == f"{k:.{digits}f}":
        digits += 1
    rel = 100.0 * (actual / length - 1.0) if length > 0 else math.inf
    rel_text = f"{rel:+.1f}" if abs(rel) >= 0.05 else f"{rel:+.1e}"
    return LatticeFill(k, actual, f"warning: {option} {length:g} m is not a whole number of "
                       f"spacings dx = {dx:g} m ({n:.{digits}f}); filled with {k} {unit}: "
                       f"{result.format(f'{actual:g}')} ({rel_text} %)")


def fluid_block(x0, y0, nx, ny, dx, rho0, jitter=0.0, rng=None, keep_top_row_height=False):
    """nx * ny fluid particles at (x0 + i dx, y0 + j dx) [m], each of volume dx^2 [m^2] (mass
    rho0 dx^2, rho0 in kg/m^3). Returns (ParticleSet, mask of the top row).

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
    particles = ParticleSet(x=x, kind=np.full(n, FLUID, np.int8), vol=np.full(n, dx * dx),
                            gid=np.zeros(n, np.int64), rho=np.full(n, rho0))
    return particles, top


def rectangular_tank(length, height, dx, n_dummy=3, rho0=1000.0, exact=True, closed=False):
    """Rectangular tank, inner corner at (0, 0): bottom wall row y = 0 for x in [0, length],
    side rows x = 0 and x = length for y in (0, height], n_dummy dummy layers outside; with
    closed=True a roof row y = height as well (its two corners like the bottom ones). Lengths
    in m, rho0 in kg/m^3. With exact=False the length and height need not be whole multiples
    of dx: the wall rows take the nearest whole number of spacings (each within half a spacing
    of dx; e.g. the seed's tank of 5.366 h). Returns a ParticleSet of WALL then DUMMY
    particles."""
    if exact:
        n_along = lattice_count(length, dx, "tank length")
        n_up = lattice_count(height, dx, "tank height")
    else:
        n_along = max(1, int(round(length / dx)))
        n_up = max(1, int(round(height / dx)))
    walls = _tank_wall_row(length, height, n_along, n_up, closed)
    wall_x = np.array([[w[0], w[1]] for w in walls])
    normal = np.array([w[2] for w in walls])
    faces = np.array([[w[3], w[4]] for w in walls])
    dummy_x, dummy_parent, dummy_offset = [], [], []
    for w, (x, y, _, face_a, face_b) in enumerate(walls):
        if face_a == face_b:
            for k in range(1, n_dummy + 1):
                o = (k * dx * face_a[0], k * dx * face_a[1])
                dummy_x.append((x + o[0], y + o[1]))
                dummy_parent.append(w)
                dummy_offset.append(o)
        else:  # corner: the two face rows and the block between them
            for k1 in range(0, n_dummy + 1):
                for k2 in range(0, n_dummy + 1):
                    if k1 == 0 and k2 == 0:
                        continue
                    o = (k1 * dx * face_a[0] + k2 * dx * face_b[0],
                         k1 * dx * face_a[1] + k2 * dx * face_b[1])
                    dummy_x.append((x + o[0], y + o[1]))
                    dummy_parent.append(w)
                    dummy_offset.append(o)
    return wall_particle_set(wall_x, normal, faces, np.array(dummy_x), dummy_parent,
                             dummy_offset, dx, rho0)


def _tank_wall_row(length, height, n_along, n_up, closed):
    """The wall particles of rectangular_tank as (x, y, normal, face_a, face_b): the bottom row
    with its corners, the side rows (and with ``closed`` the roof row, its corners at the tops
    of the side rows)."""
    spacing_x, spacing_y = length / n_along, height / n_up
    walls = []
    left, right, down, up = (-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0)
    s = 1.0 / math.sqrt(2.0)
    for i in range(n_along + 1):
        if i == 0:
            walls.append((0.0, 0.0, (-s, -s), left, down))
        elif i == n_along:
            walls.append((length, 0.0, (s, -s), right, down))
        else:
            walls.append((i * spacing_x, 0.0, down, down, down))
    for j in range(1, n_up + 1):
        if closed and j == n_up:
            walls.append((0.0, j * spacing_y, (-s, s), left, up))
            walls.append((length, j * spacing_y, (s, s), right, up))
            continue
        walls.append((0.0, j * spacing_y, left, left, left))
        walls.append((length, j * spacing_y, right, right, right))
    if closed:
        for i in range(1, n_along):
            walls.append((i * spacing_x, height, up, up, up))
    return walls


def assemble_scene_particles(parts):
    """Concatenates builder outputs (ParticleSets) and numbers the global ids 0..n-1 in that
    order."""
    particles = ParticleSet.concat(parts)
    particles.gid[:] = np.arange(len(particles))
    return particles
