"""Solid-wall boundary data: Neumann right-hand sides and dummy-particle elimination values.

Wall particles carry the Neumann condition (seed Eq. 22), n.grad p = (rho0/dt) n.(u* - U^{n+1}).
Each dummy d is the image of a parent wall particle w at x_w + offset_d and is eliminated as
p_d = p_w + offset_d . G_w, where G_w is the wall's pressure gradient known from its Neumann
data: G_w = n B for a plain wall; at a corner with face normals n_a != n_b,
G_w = [n_a; n_b]^{-1} [B_a; B_b] (isph_r_method.md 3). Both are exact for linear pressure.
"""
import math

from numba import njit

from ..particles import FLUID
from .sph import kernel_value


@njit(cache=True, inline="always")
def _neumann_value(nx, ny, ustar, wall_vel, i, rho0, dt):
    """(rho0/dt) n.(u*_i - U_i) [Pa/m] for the unit normal n = (nx, ny)."""
    return rho0 / dt * (nx * (ustar[i, 0] - wall_vel[i, 0]) + ny * (ustar[i, 1] - wall_vel[i, 1]))


@njit(cache=True)
def neumann_rhs(is_wall, normal, ustar, wall_vel, rho0, dt, out):
    """out[i] = (rho0/dt) n_i.(u*_i - U_i) [Pa/m] for wall particles (others untouched): rho0
    [kg/m^3], dt [s], the predicted velocity ustar and the wall velocity wall_vel [m/s]."""
    for i in range(is_wall.shape[0]):
        if is_wall[i]:
            out[i] = _neumann_value(normal[i, 0], normal[i, 1], ustar, wall_vel, i, rho0, dt)


@njit(cache=True)
def dummy_values(is_dummy, parent, offset, face_normals, ustar, wall_vel, rho0, dt, out):
    """out[d] = offset_d . G_parent [Pa] for every dummy d (others untouched), offset [m] and the
    parent's pressure gradient G [Pa/m] from its face normals' Neumann data (module
    docstring; rho0 [kg/m^3], dt [s], ustar and wall_vel [m/s])."""
    for d in range(is_dummy.shape[0]):
        if not is_dummy[d]:
            continue
        w = parent[d]
        ax = face_normals[w, 0, 0]
        ay = face_normals[w, 0, 1]
        bx = face_normals[w, 1, 0]
        by = face_normals[w, 1, 1]
        Ba = _neumann_value(ax, ay, ustar, wall_vel, w, rho0, dt)
        det = ax * by - ay * bx
        if abs(det) < 1e-9:
            gx = ax * Ba
            gy = ay * Ba
        else:
            Bb = _neumann_value(bx, by, ustar, wall_vel, w, rho0, dt)
            gx = (by * Ba - ay * Bb) / det
            gy = (-bx * Ba + ax * Bb) / det
        out[d] = offset[d, 0] * gx + offset[d, 1] * gy


@njit(cache=True)
def free_slip_velocity(x, plain_wall, vol, kind, normal, u, nbr_ptr, nbr_idx, h, kernel, out):
    """Velocity a wall particle lends to interpolation (the PPE source): its own normal part
    (u_i . n) n, and the tangential part of the kernel average of the fluid velocity within 2h
    (free slip), or no tangential part where no fluid is near, for particles with plain_wall set
    (walls with one face normal; a corner's Neumann data use both faces, so it keeps its own
    velocity). Other rows are copied. With
    the wall's own zero tangential velocity instead, the MLS fit of u* near the bed sees a shear
    layer of thickness h ending at the flow's toe, a spurious divergence there. u and out in
    m/s, x and h in m, vol in m^2."""
    for i in range(x.shape[0]):
        out[i, 0] = u[i, 0]
        out[i, 1] = u[i, 1]
        if not plain_wall[i]:
            continue
        sx = 0.0
        sy = 0.0
        sw = 0.0
        for s in range(nbr_ptr[i], nbr_ptr[i + 1]):
            j = nbr_idx[s]
            if kind[j] != FLUID:
                continue
            r = math.sqrt((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2)
            w = vol[j] * kernel_value(kernel, r, h)
            sx += w * u[j, 0]
            sy += w * u[j, 1]
            sw += w
        nx = normal[i, 0]
        ny = normal[i, 1]
        un = u[i, 0] * nx + u[i, 1] * ny
        if sw > 0.0:
            sx /= sw
            sy /= sw
            st = sx * nx + sy * ny
            out[i, 0] = un * nx + (sx - st * nx)
            out[i, 1] = un * ny + (sy - st * ny)
        else:
            out[i, 0] = un * nx
            out[i, 1] = un * ny
