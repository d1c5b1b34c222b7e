"""Numba kernels behind the probes: kernel-weighted point values, the connected sets of fluid
particles (the main body is the largest, parallel.largest_component) and the free-surface height
on a vertical line (wave gauges)."""
import math

import numpy as np
from numba import njit

from .graph import link_lowest, roots
from .sph import kernel_value


@njit(cache=True)
def shepard_sums(px, py, x, vol, f, use, h, kernel):
    """(sum_j f_j V_j W(|X - x_j|), sum_j V_j W) over the particles with use[j], at the point
    X = (px, py) [m] (x [m], vol V_j [m^2], h [m]): the numerator and denominator of the
    Shepard average of f (a sensor face's average), to be added over ranks before dividing.
    Both are 0 where no such particle lies within 2h."""
    num = 0.0
    den = 0.0
    for j in range(x.shape[0]):
        if not use[j]:
            continue
        r = math.sqrt((x[j, 0] - px) ** 2 + (x[j, 1] - py) ** 2)
        w = kernel_value(kernel, r, h) * vol[j]
        num += w * f[j]
        den += w
    return num, den


@njit(cache=True)
def fluid_components(x, is_fluid, nbr_ptr, nbr_idx, link):
    """Connected sets of fluid particles, two being linked when closer than ``link`` [m]: each
    particle's set representative (the lowest index in its set; non-fluid: itself)."""
    n = x.shape[0]
    parent = np.arange(n)
    l2 = link * link
    for i in range(n):
        if not is_fluid[i]:
            continue
        for s in range(nbr_ptr[i], nbr_ptr[i + 1]):
            j = nbr_idx[s]
            if j < i or not is_fluid[j]:
                continue
            if (x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2 < l2:
                link_lowest(parent, i, j)
    return roots(parent)


@njit(cache=True, inline="always")
def _fraction(px, py, x, vol, near, m, h, kernel):
    """sum_j V_j W(|X - x_j|) over the m particles listed in near[:m]."""
    s = 0.0
    for k in range(m):
        j = near[k]
        r = math.sqrt((x[j, 0] - px) ** 2 + (x[j, 1] - py) ** 2)
        s += vol[j] * kernel_value(kernel, r, h)
    return s


@njit(cache=True)
def surface_height(px, x, vol, use, h, kernel, step, tol):
    """Height of the free surface on the vertical line x = px: the highest y at which the
    kernel-summed fluid fraction phi(y) = sum_j V_j W(|(px, y) - x_j|, h) over the particles
    with use[j] falls through 0.5 (phi is ~1 inside the fluid and 0 in the air, so 0.5 marks
    the surface of the particles' cells). phi is scanned downwards in steps ``step`` from 2h
    above the highest listed particle near the line (where it is 0) to the first y with
    phi >= 0.5, then bisected to ``tol``. NaN when no particle lies within 2h of the line or
    phi stays below 0.5 down to 2h under the lowest one (a dry line). px, x, h, step, tol and
    the height returned in m, vol in m^2."""
    n = x.shape[0]
    reach = 2.0 * h
    near = np.empty(n, np.int64)       # the particles within 2h of the line (workspace)
    m = 0
    y_top = -math.inf
    y_bot = math.inf
    for j in range(n):
        if use[j] and abs(x[j, 0] - px) < reach:
            near[m] = j
            m += 1
            y_top = max(y_top, x[j, 1])
            y_bot = min(y_bot, x[j, 1])
    if m == 0:
        return math.nan
    above = y_top + reach              # phi = 0 here: every listed particle is 2h below
    below = above - step
    while _fraction(px, below, x, vol, near, m, h, kernel) < 0.5:
        above = below
        below -= step
        if below < y_bot - reach:
            return math.nan
    while above - below > tol:         # phi(below) >= 0.5 > phi(above)
        mid = 0.5 * (above + below)
        if _fraction(px, mid, x, vol, near, m, h, kernel) >= 0.5:
            below = mid
        else:
            above = mid
    return 0.5 * (above + below)
