"""Cell-list neighbour search producing CSR neighbour lists.

``neighbour_csr(x, radius)`` returns ``(indptr, indices)`` such that ``indices[indptr[i]:indptr[i+1]]``
are the particles j != i with |x_i - x_j| < radius, in cell order. Cost O(n) for a bounded
number of particles per cell; two passes (count, fill) so the output is allocated exactly once.
"""
import math

import numpy as np
from numba import njit


@njit(cache=True)
def _bin_particles(x, cell):
    """Sorts the particles into square cells of side ``cell`` over their bounding box: (cells
    along x, cells along y, each cell's start in ``order`` (CSR), the particles in cell order,
    each particle's cell)."""
    n = x.shape[0]
    xmin = x[0, 0]
    ymin = x[0, 1]
    xmax = xmin
    ymax = ymin
    for i in range(n):
        xmin = min(xmin, x[i, 0])
        ymin = min(ymin, x[i, 1])
        xmax = max(xmax, x[i, 0])
        ymax = max(ymax, x[i, 1])
    nx = int((xmax - xmin) / cell) + 1
    ny = int((ymax - ymin) / cell) + 1
    cid = np.empty(n, np.int64)
    count = np.zeros(nx * ny + 1, np.int64)
    for i in range(n):
        cx = int((x[i, 0] - xmin) / cell)
        cy = int((x[i, 1] - ymin) / cell)
        c = cy * nx + cx
        cid[i] = c
        count[c + 1] += 1
    for c in range(nx * ny):
        count[c + 1] += count[c]
    order = np.empty(n, np.int64)
    fill = count[:-1].copy()
    for i in range(n):
        c = cid[i]
        order[fill[c]] = i
        fill[c] += 1
    return nx, ny, count, order, cid


@njit(cache=True)
def _sweep(x, radius, nx, ny, start, order, cid, indptr, indices, fill):
    """Visits every pair within radius; counts (fill=False) or writes (fill=True)."""
    n = x.shape[0]
    r2 = radius * radius
    for i in range(n):
        c = cid[i]
        cy = c // nx
        cx = c - cy * nx
        k = indptr[i] if fill else 0
        for oy in range(max(cy - 1, 0), min(cy + 2, ny)):
            for ox in range(max(cx - 1, 0), min(cx + 2, nx)):
                cc = oy * nx + ox
                for s in range(start[cc], start[cc + 1]):
                    j = order[s]
                    if j == i:
                        continue
                    dx = x[i, 0] - x[j, 0]
                    dy = x[i, 1] - x[j, 1]
                    if dx * dx + dy * dy < r2:
                        if fill:
                            indices[k] = j
                        k += 1
        if not fill:
            indptr[i + 1] = k


@njit(cache=True)
def neighbour_csr(x, radius):
    """CSR lists of all j != i with |x_i - x_j| < radius (x: (n, 2) float array [m], radius > 0
    [m]), as (indptr, indices)."""
    n = x.shape[0]
    indptr = np.zeros(n + 1, np.int64)
    if n == 0:
        return indptr, np.empty(0, np.int64)
    nx, ny, start, order, cid = _bin_particles(x, radius)
    dummy = np.empty(0, np.int64)
    _sweep(x, radius, nx, ny, start, order, cid, indptr, dummy, False)
    for i in range(n):
        indptr[i + 1] += indptr[i]
    indices = np.empty(indptr[n], np.int64)
    _sweep(x, radius, nx, ny, start, order, cid, indptr, indices, True)
    return indptr, indices


@njit(cache=True, inline="always")
def insert_smallest(best, m, k, d):
    """Keeps best[:m] the sorted m <= k smallest values seen; inserts d; returns the new m."""
    if m < k:
        pos = m
        m += 1
    elif d < best[k - 1]:
        pos = k - 1
    else:
        return m
    while pos > 0 and best[pos - 1] > d:
        best[pos] = best[pos - 1]
        pos -= 1
    best[pos] = d
    return m


@njit(cache=True)
def nearest_mean_distance(x, indptr, indices, k, out):
    """out[i] = mean distance from i to its k nearest neighbours in the CSR list (or to all of
    them if it has fewer; 0 if it has none), in the units of x (m). Used for the Rankine-source
    radius R_i."""
    best = np.empty(k)
    for i in range(x.shape[0]):
        m = 0
        for s in range(indptr[i], indptr[i + 1]):
            j = indices[s]
            d = math.sqrt((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2)
            m = insert_smallest(best, m, k, d)
        acc = 0.0
        for t in range(m):
            acc += best[t]
        out[i] = acc / m if m > 0 else 0.0


@njit(cache=True)
def count_outside(x, kind, which, x0, x1, y0, y1):
    """How many particles of kind ``which`` (FLUID, WALL or DUMMY) lie outside the box
    [x0, x1] x [y0, y1] [m] (a NaN coordinate counts as outside). No arrays are made."""
    n = 0
    for i in range(x.shape[0]):
        if kind[i] == which and not (x0 <= x[i, 0] <= x1 and y0 <= x[i, 1] <= y1):
            n += 1
    return n
