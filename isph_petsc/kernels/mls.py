"""Moving-least-squares (MLS) interpolation weights F_j(x) over a candidate node list.

p(x) ~ sum_j F_j(x) p_j, with F_j(x) = w_j q(x_j - x)^T M^{-1} e_1, w_j = V_j W(|x - x_j|, h),
M = sum_j w_j q q^T and the basis q scaled by h:
  order 2 (quadratic, default)  q = [1, X, Y, X^2, XY, Y^2]   reproduces quadratics exactly
  order 1 (linear)              q = [1, X, Y]
  order 0 (Shepard)             F_j = w_j / sum w
  order -1 (plain SPH kernel)   F_j = V_j W  (not normalised; for reproducing the seed only)
The design note (isph_r_method.md 2.3) shows why quadratic reproduction is needed for the
Rankine-source rows to converge. Sparse or degenerate neighbourhoods fall back automatically:
quadratic -> linear when fewer than MIN_NODES_QUAD nodes or cond(M) > COND_MAX, linear ->
Shepard below 3 nodes; the order actually used is returned so callers can count fallbacks.
"""
import math

import numpy as np
from numba import njit

from .sph import kernel_value

ORDER_KERNEL = -1
ORDER_SHEPARD = 0
ORDER_LINEAR = 1
ORDER_QUADRATIC = 2
ORDER_NONE = -9  # no node in support
MLS_ORDERS = {"quadratic": ORDER_QUADRATIC, "linear": ORDER_LINEAR, "shepard": ORDER_SHEPARD,
              "kernel": ORDER_KERNEL}
MIN_NODES_QUAD = 8       # fewer nodes in the support: quadratic -> linear
MIN_NODES_LINEAR = 3     # fewer nodes in the support: linear -> Shepard
COND_MAX = 1e3
# Sizes of the bases and of the workspaces the callers pass in: q has QUADRATIC_TERMS entries
# (the first LINEAR_TERMS of them for the linear fit), M is QUADRATIC_TERMS x QUADRATIC_TERMS
# and its packed lower triangle has PACKED_TERMS entries.
QUADRATIC_TERMS = 6
LINEAR_TERMS = 3
PACKED_TERMS = QUADRATIC_TERMS * (QUADRATIC_TERMS + 1) // 2


@njit(cache=True, inline="always")
def _basis(order, X, Y, q):
    """q = the basis of ``order`` at the h-scaled offset (X, Y): [1, X, Y, X^2, XY, Y^2] (its
    first 1, LINEAR_TERMS or QUADRATIC_TERMS entries)."""
    q[0] = 1.0
    if order >= ORDER_LINEAR:
        q[1] = X
        q[2] = Y
    if order >= ORDER_QUADRATIC:
        q[3] = X * X
        q[4] = X * Y
        q[5] = Y * Y


@njit(cache=True)
def _cholesky_factor(M, m):
    """Overwrites the lower triangle of M[:m, :m] with its Cholesky factor L. Returns an estimate
    of cond(M) = (max L_ii / min L_ii)^2, or inf if M is not numerically positive definite."""
    lmax = 0.0
    lmin = np.inf
    for j in range(m):
        s = M[j, j]
        for k in range(j):
            s -= M[j, k] * M[j, k]
        if s <= 1e-300:
            return np.inf
        d = math.sqrt(s)
        M[j, j] = d
        lmax = max(lmax, d)
        lmin = min(lmin, d)
        for i in range(j + 1, m):
            t = M[i, j]
            for k in range(j):
                t -= M[i, k] * M[j, k]
            M[i, j] = t / d
    return (lmax / lmin) ** 2


@njit(cache=True)
def _cholesky_solve(M, m, b):
    """Solves L L^T z = b in place (b overwritten by z), L from ``_cholesky_factor``."""
    for i in range(m):
        t = b[i]
        for k in range(i):
            t -= M[i, k] * b[k]
        b[i] = t / M[i, i]
    for i in range(m - 1, -1, -1):
        t = b[i]
        for k in range(i + 1, m):
            t -= M[k, i] * b[k]
        b[i] = t / M[i, i]


@njit(cache=True)
def _cholesky_solve_e1(M, m, a):
    """Solves M a = e_1 (M overwritten by its factor); returns the cond estimate (inf: failed)."""
    cond = _cholesky_factor(M, m)
    if cond < np.inf:
        for i in range(m):
            a[i] = 1.0 if i == 0 else 0.0
        _cholesky_solve(M, m, a)
    return cond


@njit(cache=True)
def mls_weights(px, py, cand, nc, x, vol, h, kernel, order, F, M, a, q):
    """Fills F[s] = F_{cand[s]}(px, py) for s < nc (zero outside the kernel support; the point
    (px, py), x and h in m, vol in m^2; F is dimensionless) and returns the MLS order actually
    used (ORDER_NONE if no node lies in the support).

    Workspaces M (QUADRATIC_TERMS^2), a and q (QUADRATIC_TERMS each) are passed in so the
    per-point call allocates nothing.
    """
    support2 = (2.0 * h) ** 2
    n_support = 0
    wsum = 0.0
    for s in range(nc):
        j = cand[s]
        dx = x[j, 0] - px
        dy = x[j, 1] - py
        r2 = dx * dx + dy * dy
        if r2 < support2:
            w = vol[j] * kernel_value(kernel, math.sqrt(r2), h)
            F[s] = w
            if w > 0.0:
                n_support += 1
                wsum += w
        else:
            F[s] = 0.0
    if n_support == 0:
        return ORDER_NONE
    if order == ORDER_KERNEL:
        return ORDER_KERNEL
    use = order
    if use == ORDER_QUADRATIC and n_support < MIN_NODES_QUAD:
        use = ORDER_LINEAR
    if use == ORDER_LINEAR and n_support < MIN_NODES_LINEAR:
        use = ORDER_SHEPARD
    inv_h = 1.0 / h
    while use >= ORDER_LINEAR:
        if use == ORDER_LINEAR and n_support < MIN_NODES_LINEAR:
            break
        m = QUADRATIC_TERMS if use == ORDER_QUADRATIC else LINEAR_TERMS
        for i in range(m):
            for k in range(m):
                M[i, k] = 0.0
        for s in range(nc):
            w = F[s]
            if w == 0.0:
                continue
            j = cand[s]
            _basis(use, (x[j, 0] - px) * inv_h, (x[j, 1] - py) * inv_h, q)
            for i in range(m):
                wqi = w * q[i]
                for k in range(i + 1):
                    M[i, k] += wqi * q[k]
        cond = _cholesky_solve_e1(M, m, a)
        if cond <= COND_MAX:
            for s in range(nc):
                w = F[s]
                if w == 0.0:
                    continue
                j = cand[s]
                _basis(use, (x[j, 0] - px) * inv_h, (x[j, 1] - py) * inv_h, q)
                t = 0.0
                for i in range(m):
                    t += q[i] * a[i]
                F[s] = w * t
            return use
        use -= 1
    inv = 1.0 / wsum
    for s in range(nc):
        F[s] *= inv
    return ORDER_SHEPARD


# --- Fast path for many evaluation points near one centre (the Rankine circle of a row) -------
# The quadratic space is translation invariant, so the MLS fit at any point x can use a basis
# centred at the row's particle x_c: F_j(x) = w_j(x) q_j^T M(x)^{-1} q(x - x_c), with
# q_j = q(x_j - x_c) and M(x) = sum_j w_j(x) q_j q_j^T. The products q_j q_j^T are computed once
# per row (``prepare_candidates``) and reused by every circle point (``mls_point``). The linear
# fit uses the top-left 3x3 block of the same M, Shepard its first entry.

@njit(cache=True, fastmath=True)
def prepare_candidates(xc, yc, cand, nc, x, h, rel, qc, Qc):
    """rel[s] = x_cand[s] - x_c [m] for the centre x_c = (xc, yc) [m]; qc[s] = q(rel / h)
    (QUADRATIC_TERMS terms); Qc[s] = packed lower triangle of qc qc^T (PACKED_TERMS terms)."""
    inv_h = 1.0 / h
    for s in range(nc):
        j = cand[s]
        dx = x[j, 0] - xc
        dy = x[j, 1] - yc
        rel[s, 0] = dx
        rel[s, 1] = dy
        X = dx * inv_h
        Y = dy * inv_h
        qc[s, 0] = 1.0
        qc[s, 1] = X
        qc[s, 2] = Y
        qc[s, 3] = X * X
        qc[s, 4] = X * Y
        qc[s, 5] = Y * Y
        t = 0
        for i in range(QUADRATIC_TERMS):
            for k in range(i + 1):
                Qc[s, t] = qc[s, i] * qc[s, k]
                t += 1


@njit(cache=True, fastmath=True)
def mls_point(ex, ey, cand, nc, rel, qc, Qc, vol, h, kernel, order, F, M, a, Mp):
    """MLS weights F[0:nc] at the point x_c + (ex, ey) [m] from prepared candidates; returns the
    order used (same fallback rules as ``mls_weights``). Workspaces: M (QUADRATIC_TERMS^2), a
    (QUADRATIC_TERMS), Mp (PACKED_TERMS)."""
    support2 = (2.0 * h) ** 2
    for t in range(PACKED_TERMS):
        Mp[t] = 0.0
    n_support = 0
    for s in range(nc):
        dx = rel[s, 0] - ex
        dy = rel[s, 1] - ey
        r2 = dx * dx + dy * dy
        w = 0.0
        if r2 < support2:
            w = vol[cand[s]] * kernel_value(kernel, math.sqrt(r2), h)
        F[s] = w
        if w > 0.0:
            n_support += 1
            for t in range(PACKED_TERMS):
                Mp[t] += w * Qc[s, t]
    if n_support == 0:
        return ORDER_NONE
    if order == ORDER_KERNEL:
        return ORDER_KERNEL
    use = order
    if use == ORDER_QUADRATIC and n_support < MIN_NODES_QUAD:
        use = ORDER_LINEAR
    X = ex / h
    Y = ey / h
    while use >= ORDER_LINEAR:
        if use == ORDER_LINEAR and n_support < MIN_NODES_LINEAR:
            break
        m = QUADRATIC_TERMS if use == ORDER_QUADRATIC else LINEAR_TERMS
        t = 0
        for i in range(QUADRATIC_TERMS):
            for k in range(i + 1):
                if i < m:
                    M[i, k] = Mp[t]
                t += 1
        cond = _cholesky_factor(M, m)
        if cond <= COND_MAX:
            # F_j = w_j q_j^T M^{-1} q(X, Y): the basis is centred at x_c, not at the point
            rhs = a
            rhs[0] = 1.0
            rhs[1] = X
            rhs[2] = Y
            if m == QUADRATIC_TERMS:
                rhs[3] = X * X
                rhs[4] = X * Y
                rhs[5] = Y * Y
            _cholesky_solve(M, m, rhs)
            for s in range(nc):
                w = F[s]
                if w != 0.0:
                    tt = 0.0
                    for i in range(m):
                        tt += qc[s, i] * rhs[i]
                    F[s] = w * tt
            return use
        use -= 1
    inv = 1.0 / Mp[0]
    for s in range(nc):
        F[s] *= inv
    return ORDER_SHEPARD
