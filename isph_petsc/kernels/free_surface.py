"""Free-surface identification of fluid particles (isph_r_method.md 4), numba kernels.

``surface_functions`` evaluates, for every fluid particle, the auxiliary functions over its
fluid, wall and dummy neighbours within the kernel support 2h (so walls never look like a
surface):
  div_r   position divergence  -sum_j V_j r_ij dW/dr      (2 in a full 2-D support)
  asym    neighbour asymmetry  |sum_j (x_j - x_i)/r_ij| / N_i   (0 in a full support)
  normal  unit outward normal  -sum_j V_j grad_i W_ij / |.|
  count   fluid neighbours within 2h
``mixed_detector`` flags as free surface: splash particles (fewer than min_neighbours fluid
neighbours, however many wall particles are near: a lone drop hitting a wall carries no
pressure) and
particles of a dispersed cloud (rho*/rho0 < dispersed_ratio, whose umbrella test is meaningless
because sparse neighbours surround them), and
candidates (rho*/rho0 < density_ratio, div_r < min_div_r or asym > max_asym) whose umbrella
on the outward side holds no particle (Marrone et al. 2010 scan region of radius ``scan``
around T = x_i + scan n_i). The thresholds are calibrated by tests/unit/test_free_surface.py.
"""
import math

from numba import njit

from ..particles import FLUID
from .sph import kernel_dwdr


@njit(cache=True)
def surface_functions(x, kind, vol, nbr_ptr, nbr_idx, h, kernel, div_r, asym, normal, count):
    """The auxiliary functions of the module docstring for every fluid particle i, over its
    neighbours within 2h (x, h [m], vol [m^2]): div_r[i] (dimensionless), asym[i] (1 without
    neighbours), the unit outward normal[i] ((0, 1) where the sum vanishes) and count[i] (its
    fluid neighbours). Other particles' entries are left untouched."""
    support = 2.0 * h
    for i in range(x.shape[0]):
        if kind[i] != FLUID:
            continue
        d = 0.0
        ax = 0.0
        ay = 0.0
        nx = 0.0
        ny = 0.0
        c = 0
        na = 0
        for s in range(nbr_ptr[i], nbr_ptr[i + 1]):
            j = nbr_idx[s]
            rx = x[j, 0] - x[i, 0]
            ry = x[j, 1] - x[i, 1]
            r = math.sqrt(rx * rx + ry * ry)
            if r >= support or r == 0.0:
                continue
            w = kernel_dwdr(kernel, r, h)
            d -= vol[j] * r * w
            ax += rx / r
            ay += ry / r
            na += 1
            # grad_i W = w (x_i - x_j)/r; the normal is -sum V grad_i W = sum V w (x_j - x_i)/r
            nx += vol[j] * w * rx / r
            ny += vol[j] * w * ry / r
            if kind[j] == FLUID:
                c += 1
        div_r[i] = d
        count[i] = c
        asym[i] = math.sqrt(ax * ax + ay * ay) / na if na > 0 else 1.0
        # w < 0, so sum V w (x_j - x_i)/r points away from the neighbours: outward
        nn = math.sqrt(nx * nx + ny * ny)
        if nn > 0.0:
            normal[i, 0] = nx / nn
            normal[i, 1] = ny / nn
        else:
            normal[i, 0] = 0.0
            normal[i, 1] = 1.0


@njit(cache=True)
def umbrella_empty(i, x, kind, nbr_ptr, nbr_idx, nx, ny, scan):
    """True if no neighbour of i lies in the scan region on the outward side (Marrone et al.
    2010) of the unit normal (nx, ny), scan [m]. Wall and dummy particles count only in the
    near (cone) part of the region, so a wall facing the particle closes its umbrella (a fluid
    particle with a gap to the wall is not a surface), while a dry wall standing beside the
    water line, whose particles reach only the far part, does not hide the contact-line
    particle. Far (r >= sqrt2 scan) neighbours within ``scan`` of T = x_i + scan n, near ones
    with |t.(x_j - x_i)| + |n.(x_j - T)| < scan. A 1e-6 margin keeps the exactly-diagonal
    lattice neighbour (on the region's edge) outside whatever the rounding."""
    lim = scan * (1.0 - 1e-6)
    tx = x[i, 0] + scan * nx
    ty = x[i, 1] + scan * ny
    r_near = math.sqrt(2.0) * scan
    for s in range(nbr_ptr[i], nbr_ptr[i + 1]):
        j = nbr_idx[s]
        rx = x[j, 0] - x[i, 0]
        ry = x[j, 1] - x[i, 1]
        r = math.sqrt(rx * rx + ry * ry)
        if r >= r_near:
            if kind[j] != FLUID:
                continue
            if math.sqrt((x[j, 0] - tx) ** 2 + (x[j, 1] - ty) ** 2) < lim:
                return False
        else:
            tang = abs(-ny * rx + nx * ry)
            norm = abs(nx * (x[j, 0] - tx) + ny * (x[j, 1] - ty))
            if tang + norm < lim:
                return False
    return True


@njit(cache=True)
def mixed_detector(x, kind, rho_ratio, div_r, asym, normal, count, nbr_ptr, nbr_idx,
                   density_ratio, min_div_r, max_asym, min_neighbours, dispersed_ratio, scan, out):
    """out[i] = free-surface flag of fluid particle i (others False), by the rules of the
    module docstring, from the ratio rho_ratio = rho*/rho0 and the functions of
    surface_functions; scan is the umbrella radius [m]. Returns the number of candidates that
    went to the umbrella test."""
    n_cand = 0
    for i in range(x.shape[0]):
        out[i] = False
        if kind[i] != FLUID:
            continue
        if count[i] < min_neighbours or rho_ratio[i] < dispersed_ratio:
            out[i] = True
            continue
        if rho_ratio[i] < density_ratio or div_r[i] < min_div_r or asym[i] > max_asym:
            n_cand += 1
            out[i] = umbrella_empty(i, x, kind, nbr_ptr, nbr_idx, normal[i, 0], normal[i, 1], scan)
    return n_cand


@njit(cache=True)
def near_surface(x, kind, free_surface, nbr_ptr, nbr_idx, radius, out):
    """out[i] = fluid particle i is on the free surface or has a free-surface particle closer
    than radius [m] (its kernel support is truncated by the surface); for other particles,
    their own free_surface flag."""
    r2 = radius * radius
    for i in range(x.shape[0]):
        out[i] = free_surface[i]
        if kind[i] != FLUID or out[i]:
            continue
        for s in range(nbr_ptr[i], nbr_ptr[i + 1]):
            j = nbr_idx[s]
            if free_surface[j] and (x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2 < r2:
                out[i] = True
                break
