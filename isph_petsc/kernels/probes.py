"""Numba kernels behind the probes: kernel-weighted point values and the connected main body."""
import math

import numpy as np
from numba import njit

from .graph import find_root
from .sph import kernel_value


@njit(cache=True)
def shepard_at(px, py, x, vol, f, use, h, kernel):
    """sum_j f_j V_j W(|X - x_j|) / sum_j V_j W over particles with use[j] (a sensor face's
    average; NaN where no such particle lies within 2h, e.g. a dry sensor reads 0 instead)."""
    num = 0.0
    den = 0.0
    for j in range(x.shape[0]):
        if not use[j]:
            continue
        r = math.sqrt((x[j, 0] - px) ** 2 + (x[j, 1] - py) ** 2)
        w = kernel_value(kernel, r, h) * vol[j]
        num += w * f[j]
        den += w
    if den == 0.0:
        return math.nan
    return num / den


@njit(cache=True)
def main_body(x, is_fluid, nbr_ptr, nbr_idx, link):
    """Mask of the largest connected set of fluid particles, two being linked when closer
    than ``link``: the flow without detached spray and droplets."""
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
                a = find_root(parent, i)
                b = find_root(parent, j)
                if a != b:
                    parent[max(a, b)] = min(a, b)
    size = np.zeros(n, np.int64)
    for i in range(n):
        if is_fluid[i]:
            size[find_root(parent, i)] += 1
    best = np.argmax(size)
    out = np.zeros(n, np.bool_)
    for i in range(n):
        if is_fluid[i] and find_root(parent, i) == best:
            out[i] = True
    return out
