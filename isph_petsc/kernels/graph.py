"""Graph checks on the assembled pressure matrix."""
import numpy as np
from numba import njit


@njit(cache=True)
def find_root(parent, a):
    """Union-find root of a, with path halving."""
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


@njit(cache=True)
def blocks_without_dirichlet(indptr, cols, col_offset, dlink):
    """Connected components of the (symmetrised) matrix graph of a square local CSR block whose
    columns are global ids col_offset..col_offset+nrows-1. dlink[r] marks rows that are Dirichlet
    rows or had a Dirichlet column moved to their right-hand side. Returns a boolean mask of the
    rows that lie in a component with no such row: that block is a pure-Neumann problem with a
    singular matrix (isph_r_method.md 4, safeguard). Also returns each row's component root."""
    n = indptr.shape[0] - 1
    parent = np.arange(n)
    for r in range(n):
        for s in range(indptr[r], indptr[r + 1]):
            c = cols[s] - col_offset
            if 0 <= c < n:
                ra = find_root(parent, r)
                rb = find_root(parent, c)
                if ra != rb:
                    parent[ra] = rb
    has_d = np.zeros(n, np.bool_)
    for r in range(n):
        if dlink[r]:
            has_d[find_root(parent, r)] = True
    out = np.empty(n, np.bool_)
    root = np.empty(n, np.int64)
    for r in range(n):
        root[r] = find_root(parent, r)
        out[r] = not has_d[root[r]]
    return out, root
