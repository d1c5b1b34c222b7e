"""Rows of the Rankine-source pressure equation (ISPH_R), assembled as CSR.

Row kinds (``row_type`` per particle):
  NONE       dummy particle: not an unknown, eliminated as p_d = p_parent + dummy_value_d
  INNER      fluid particle: the seed's Eq. (17) with MLS interpolation on a circle of radius R_i,
               A_ij = (1/N) sum_k F_j(x_i + R_i e_k) - F_j(x_i)
               B_i  = gamma (rho0 - rho*_i) R_i^2 / (4 dt^2)
                      + w (rho0/dt) R_i/(2N) sum_k sum_j F_j(x_ik) u*_j . e_k
             with the divergence part's weight w = 1 - gamma in the seed's mixed source
             (assemble_rows' div_weight; 1 with a carried continuity density, whose rho^n
             has no predicted part for the divergence to make up)
             (isph_r_method.md 2.1-2.3; A applied to |x - x_i|^2 gives R_i^2)
  NEUMANN    wall particle: weighted-least-squares normal derivative n.grad p = B_i (2.3, 3)
  DIRICHLET  identity row p_i = p_D (free surface: p_D = 0); its column is moved to the
             right-hand side of every other row, so the other rows do not couple through it
  INTERP     wall particle with too few fluid neighbours, or a fluid particle whose inner row is
             unhealthy (MIN_DIAGONAL_RATIO_*): p_i - sum_{j != i} S_j(x_i) p_j = 0 with Shepard
             weights S (a convex average of the neighbours)
Row equilibration (isph_r_method.md 8): inner rows times -4 dx^2 / R_i^2 (a positive-diagonal
approximation of -dx^2 lap p), Neumann rows times dx, so every row is O(1).
Columns are global row ids (``row_of``), so the same kernel assembles the local rows of a
distributed matrix once ghosts carry their owners' row ids.
"""
import math

import numpy as np
from numba import njit

from ..particles import DUMMY, FLUID, WALL
from .mls import (ORDER_LINEAR, ORDER_NONE, ORDER_SHEPARD, PACKED_TERMS, QUADRATIC_TERMS, mls_point,
                  mls_weights, prepare_candidates)
from .neighbours import insert_smallest
from .sph import kernel_value

NONE = 0
INNER = 1
NEUMANN = 2
DIRICHLET = 3
INTERP = 4
# An inner row whose diagonal -A_ii is below this fraction of sum_j |A_ij| comes from a sparse,
# clumped or one-sided neighbourhood; it is replaced by an interpolation row, since such rows
# let single-particle pressure spikes grow. Measured on still water: with the nodal centre the
# ratio is 0.72 on a lattice and >= 0.61 at 30 % jitter; with the MLS centre 0.76 on a lattice
# but down to 0.26 at 30 % jitter, hence the two thresholds.
MIN_DIAGONAL_RATIO_NODAL = 0.4
MIN_DIAGONAL_RATIO_MLS = 0.2
ROW_TYPE_NAMES = {NONE: "dummy", INNER: "inner", NEUMANN: "neumann", DIRICHLET: "dirichlet",
                  INTERP: "interp"}
# The entries of the ``counts`` array that assemble_rows returns: counts[order +
# COUNT_ORDER_OFFSET] the MLS evaluations that used each order (ORDER_NONE at index 0), then the
# rows converted to interpolation rows, and the inner rows whose bias factor (``_inner_row``) fell
# outside [1/8, 8] and were left unscaled, and the inner rows blended towards a target (blend < 1).
COUNT_ORDER_OFFSET = -ORDER_NONE
COUNT_SHEET_BLENDED = 16
COUNT_BIAS_UNSCALED = 17
COUNT_INNER_TO_INTERP = 18
COUNT_NEUMANN_TO_INTERP = 19
N_COUNTS = 20


@njit(cache=True)
def _inner_row(i, cand, nc, x, vol, R, ustar, h, kernel, order, ntheta, acc, F, M, a, Mp, rel, qc,
               Qc, counts, nodal_centre, bias_corrected):
    """Accumulates the unscaled inner row of i into acc[0:nc]; returns the velocity part of the
    source, R_i/(2N) sum_k sum_j F_j(x_ik) u*_j.e_k (without the rho0/dt factor).

    The row's pressure part is the circle mean of the interpolated p minus the centre term.
    An interpolation that reproduces linear but not quadratic fields (linear MLS, Shepard; a
    quadratic fit's fallback) reads p(x_ik) + (m_k/4) lap p at a circle point for the Laplacian
    part of p's curvature, with m_k = sum_j F_j(x_ik) |x_j - x_ik|^2 (0 for a quadratic fit),
    and so does the MLS centre with its m_c (the nodal p_i: m_c = 0). The row then measures
    ((R_i^2 + mean_k m_k - m_c)/4) lap p where the source is (R_i^2/4) of it: with the nodal
    centre and linear MLS at R_i = 0.57 dx a factor 4.3 (the design note's 4.6), a pressure
    4.3 times too weak for its source. With ``bias_corrected`` the row's pressure part is
    scaled by R_i^2 / (R_i^2 + mean_k m_k - m_c), which makes it consistent for the Laplacian
    (the isotropic part of the Hessian; exact on a quadratic p whenever the moments are
    isotropic). Only linear and Shepard fits carry the term (a quadratic fit's m_k is 0, so a
    row of quadratic fits is left bit for bit as it is); a factor outside [1/8, 8] (a
    degenerate support) leaves the row as it is, counted in counts[COUNT_BIAS_UNSCALED]."""
    Ri = R[i]
    inv_n = 1.0 / ntheta
    src = 0.0
    bias = 0.0
    prepare_candidates(x[i, 0], x[i, 1], cand, nc, x, h, rel, qc, Qc)
    for k in range(ntheta):
        th = 2.0 * math.pi * (k + 0.5) * inv_n
        ex = math.cos(th)
        ey = math.sin(th)
        px = Ri * ex
        py = Ri * ey
        used = mls_point(px, py, cand, nc, rel, qc, Qc, vol, h, kernel, order, F, M, a, Mp)
        counts[used + COUNT_ORDER_OFFSET] += 1
        biased = bias_corrected and (used == ORDER_LINEAR or used == ORDER_SHEPARD)
        for s in range(nc):
            f = F[s]
            if f != 0.0:
                acc[s] += f * inv_n
                j = cand[s]
                src += f * (ustar[j, 0] * ex + ustar[j, 1] * ey)
                if biased:
                    bias += f * inv_n * ((rel[s, 0] - px) ** 2 + (rel[s, 1] - py) ** 2)
    if nodal_centre:
        acc[0] -= 1.0       # cand[0] is i itself
    else:
        used = mls_point(0.0, 0.0, cand, nc, rel, qc, Qc, vol, h, kernel, order, F, M, a, Mp)
        counts[used + COUNT_ORDER_OFFSET] += 1
        biased = bias_corrected and (used == ORDER_LINEAR or used == ORDER_SHEPARD)
        for s in range(nc):
            acc[s] -= F[s]
            if biased:
                bias -= F[s] * (rel[s, 0] ** 2 + rel[s, 1] ** 2)
    if bias != 0.0:
        factor = Ri * Ri / (Ri * Ri + bias) if Ri * Ri + bias > 0.0 else 0.0
        if 0.125 <= factor <= 8.0:
            for s in range(nc):
                acc[s] *= factor
        else:
            counts[COUNT_BIAS_UNSCALED] += 1
    return src * Ri * 0.5 * inv_n


@njit(cache=True)
def rankine_divergence(n_owned, x, vol, row_type, R, u_a, u_b, nbr_ptr, nbr_idx, h, kernel,
                       order, ntheta, low_order, out_a, out_b):
    """The Rankine rows' discrete divergence of two velocity fields u_a and u_b [m/s] at the
    owned rows of kind ``row_type`` == INNER: 4/R_i^2 times the velocity part of their source,
    R_i/(2N) sum_k sum_j F_j(x_ik) u_j . e_k (1/s; the operator the pressure equation uses,
    isph_r_method.md 2.3), into out_a and out_b (other entries untouched). For the projection
    check: D u^{n+1} / D u* says how much of the divergence the step left."""
    nrows, capacity, max_stencil = _row_sizes(n_owned, row_type, nbr_ptr)
    cand, acc, F, M, a, q, Mp, rel, qc, Qc, pos = _workspaces(max_stencil, x.shape[0])
    counts = np.zeros(N_COUNTS, np.int64)
    inv_n = 1.0 / ntheta
    for i in range(n_owned):
        if row_type[i] != INNER:
            continue
        nc = _stencil(i, nbr_ptr, nbr_idx, cand, acc)
        order_i = min(order, ORDER_LINEAR) if low_order[i] else order
        prepare_candidates(x[i, 0], x[i, 1], cand, nc, x, h, rel, qc, Qc)
        Ri = R[i]
        sa = 0.0
        sb = 0.0
        for k in range(ntheta):
            th = 2.0 * math.pi * (k + 0.5) * inv_n
            ex = math.cos(th)
            ey = math.sin(th)
            mls_point(Ri * ex, Ri * ey, cand, nc, rel, qc, Qc, vol, h, kernel, order_i, F, M,
                      a, Mp)
            for s in range(nc):
                f = F[s]
                if f != 0.0:
                    j = cand[s]
                    sa += f * (u_a[j, 0] * ex + u_a[j, 1] * ey)
                    sb += f * (u_b[j, 0] * ex + u_b[j, 1] * ey)
        out_a[i] = 2.0 * sa * inv_n / Ri
        out_b[i] = 2.0 * sb * inv_n / Ri


@njit(cache=True)
def _neumann_row(i, cand, nc, x, row_type, normal, h, kernel, acc):
    """Weighted least-squares n.grad p at wall particle i over fluid and wall neighbours within
    2h (dummies excluded). Returns False if the 2x2 moment matrix is singular."""
    support = 2.0 * h
    l00 = 0.0
    l01 = 0.0
    l11 = 0.0
    for s in range(1, nc):
        j = cand[s]
        if row_type[j] == NONE:
            continue
        dx = x[j, 0] - x[i, 0]
        dy = x[j, 1] - x[i, 1]
        r2 = dx * dx + dy * dy
        r = math.sqrt(r2)
        if r >= support or r == 0.0:
            continue
        w = kernel_value(kernel, r, h) / r2
        l00 += w * dx * dx
        l01 += w * dx * dy
        l11 += w * dy * dy
    det = l00 * l11 - l01 * l01
    if det <= 1e-12 * (l00 * l11 + 1e-300) or l00 == 0.0:
        return False
    # c = L^{-1} n
    nx = normal[i, 0]
    ny = normal[i, 1]
    cx = (l11 * nx - l01 * ny) / det
    cy = (-l01 * nx + l00 * ny) / det
    for s in range(1, nc):
        j = cand[s]
        if row_type[j] == NONE:
            continue
        dx = x[j, 0] - x[i, 0]
        dy = x[j, 1] - x[i, 1]
        r2 = dx * dx + dy * dy
        r = math.sqrt(r2)
        if r >= support or r == 0.0:
            continue
        J = kernel_value(kernel, r, h) / r2 * (cx * dx + cy * dy)
        acc[s] += J
        acc[0] -= J
    return True


@njit(cache=True)
def _row_sizes(n_owned, row_type, nbr_ptr):
    """(number of rows, a bound on their nonzeros, the largest stencil: the particle and its
    neighbours) of the owned particles with row_type != NONE."""
    nrows = 0
    capacity = 0
    max_stencil = 1
    for i in range(n_owned):
        if row_type[i] != NONE:
            nrows += 1
            stencil = nbr_ptr[i + 1] - nbr_ptr[i] + 1
            capacity += stencil
            max_stencil = max(max_stencil, stencil)
    return nrows, capacity, max_stencil


@njit(cache=True)
def _workspaces(max_stencil, n):
    """The workspaces of assemble_rows, allocated once per call: a row's stencil ``cand`` and
    its slot values ``acc``, those of the MLS evaluations (mls.py: F, M, a, q, Mp, rel, qc,
    Qc) and the particle -> slot map ``pos`` of a row (all -1)."""
    cand = np.empty(max_stencil, np.int64)
    acc = np.empty(max_stencil)
    F = np.empty(max_stencil)
    M = np.empty((QUADRATIC_TERMS, QUADRATIC_TERMS))
    a = np.empty(QUADRATIC_TERMS)
    q = np.empty(QUADRATIC_TERMS)
    Mp = np.empty(PACKED_TERMS)
    rel = np.empty((max_stencil, 2))
    qc = np.empty((max_stencil, QUADRATIC_TERMS))
    Qc = np.empty((max_stencil, PACKED_TERMS))
    pos = np.full(n, -1, np.int64)
    return cand, acc, F, M, a, q, Mp, rel, qc, Qc, pos


@njit(cache=True)
def _stencil(i, nbr_ptr, nbr_idx, cand, acc):
    """cand[0:nc] = i, then its neighbours; acc[0:nc] = 0. Returns nc."""
    cand[0] = i
    nc = 1
    for s in range(nbr_ptr[i], nbr_ptr[i + 1]):
        cand[nc] = nbr_idx[s]
        nc += 1
    _clear(acc, nc)
    return nc


@njit(cache=True, inline="always")
def _clear(acc, nc):
    """acc[0:nc] = 0 (a row that is assembled again as another kind)."""
    for s in range(nc):
        acc[s] = 0.0


@njit(cache=True)
def _unhealthy(acc, nc, nodal_centre):
    """True if the inner row acc[0:nc] has a diagonal -A_ii below MIN_DIAGONAL_RATIO_* of
    sum_j |A_ij| (a sparse, clumped or one-sided neighbourhood)."""
    off_diagonal = 0.0
    for s in range(1, nc):
        off_diagonal += abs(acc[s])
    ratio = MIN_DIAGONAL_RATIO_NODAL if nodal_centre else MIN_DIAGONAL_RATIO_MLS
    return -acc[0] < ratio * off_diagonal


@njit(cache=True)
def _interp_row(i, cand, nc, x, vol, h, kernel, F, M, a, q, acc, counts, order=ORDER_SHEPARD):
    """The interpolation row p_i - sum_j S_j(x_i) p_j into acc[0:nc]. Shepard weights (the
    default ``order``): positive and summing to one, so an interpolation row is a convex
    average and cannot create a pressure extremum (higher-order MLS weights change sign and
    let clusters of such rows amplify spikes); ORDER_LINEAR for a blended row's target."""
    used = mls_weights(x[i, 0], x[i, 1], cand[1:], nc - 1, x, vol, h, kernel, order, F,
                       M, a, q)
    counts[used + COUNT_ORDER_OFFSET] += 1
    acc[0] = 1.0
    for s in range(1, nc):
        acc[s] = -F[s - 1]


@njit(cache=True)
def _merge_columns(i, r, cand, nc, acc, b, scale, row_type, row_of, parent, dummy_value,
                   p_dirichlet, pos, cols, vals, nnz, dlink):
    """Writes the slots acc[0:nc] of row r (particle i) as columns from cols[nnz] on: a dummy's
    slot folds into its parent's column (its elimination value dummy_value goes to the
    right-hand side b), a Dirichlet column's value p_dirichlet goes to b (and dlink[r] is set).
    The row's values are then scaled by ``scale``. pos (particle -> slot of the row) is all -1
    on entry and on return. Returns (the new nnz, b)."""
    start = nnz
    for s in range(nc):
        v = acc[s]
        if v == 0.0:
            continue
        j = cand[s]
        key = j
        if row_type[j] == NONE:
            b -= v * dummy_value[j]
            key = parent[j]
        if key != i and row_type[key] == DIRICHLET:
            b -= v * p_dirichlet[key]
            dlink[r] = True
            continue
        slot = pos[key]
        if slot < 0:
            pos[key] = nnz
            cols[nnz] = row_of[key]
            vals[nnz] = v
            nnz += 1
        else:
            vals[slot] += v
    for t in range(start, nnz):
        vals[t] *= scale
    # reset the scatter map through the columns just written (each maps back to its key)
    for s in range(nc):
        j = cand[s]
        pos[j] = -1
        if row_type[j] == NONE:
            pos[parent[j]] = -1
    return nnz, b


@njit(cache=True)
def assemble_rows(n_owned, x, vol, row_type, row_of, parent, dummy_value, p_dirichlet, R,
                  normal, wall_rhs, ustar, rho_star, nbr_ptr, nbr_idx, h, kernel, order, ntheta,
                  gamma, div_weight, rho0, dt, dx, equilibrate, nodal_centre, used_type,
                  low_order, bias_corrected, blend, blend_order):
    """CSR rows (local rows, global columns) of the pressure system for the owned particles
    0..n_owned-1 with row_type != NONE, in particle order. Units: x, R, h, dx [m], vol [m^2],
    ustar [m/s], rho_star, rho0 [kg/m^3], dt [s], dummy_value, p_dirichlet [Pa], wall_rhs
    [Pa/m]. The coefficients of inner and interpolation rows are dimensionless and their
    right-hand sides in Pa; Neumann rows are in 1/m and Pa/m, times dx (Pa) when equilibrated.

    Returns (indptr, cols, vals, rhs, row_particle, dlink, counts). dlink[r] says row r is a
    Dirichlet row or couples to one (its value moved to the right-hand side): a connected block
    with no such row is singular. counts[order + COUNT_ORDER_OFFSET] is the number of MLS
    evaluations that used each order (ORDER_NONE at index 0); counts[COUNT_NEUMANN_TO_INTERP]
    the Neumann rows that fell back to INTERP because their moment matrix was singular;
    counts[COUNT_INNER_TO_INTERP] the inner rows that became INTERP rows (diagonal ratio below
    MIN_DIAGONAL_RATIO_*). used_type[i] receives the row kind actually assembled for particle
    i (row_type with those conversions). Inner rows with low_order[i] set use linear MLS at
    most (rows next to the free surface). bias_corrected: the inner rows' pressure part is
    scaled to the source's Laplacian (``_inner_row``). blend[i] < 1 makes particle i's inner
    row blend[i] times itself plus (1 - blend[i]) times a target row, in the equilibrated
    row's units (pressure_system.sheet_weights: rows in thin sheets and spray): the free
    surface's p_i = 0 with blend_order ORDER_NONE, else the interpolation row
    p_i - sum_j F_j(x_i) p_j of the neighbours at that MLS order (ORDER_SHEPARD,
    ORDER_LINEAR: hydrostatic to the interpolation's error instead of pulled to 0).
    """
    nrows, capacity, max_stencil = _row_sizes(n_owned, row_type, nbr_ptr)
    indptr = np.zeros(nrows + 1, np.int64)
    cols = np.empty(capacity, np.int64)
    vals = np.empty(capacity)
    rhs = np.zeros(nrows)
    row_particle = np.empty(nrows, np.int64)
    dlink = np.zeros(nrows, np.bool_)
    counts = np.zeros(N_COUNTS, np.int64)
    cand, acc, F, M, a, q, Mp, rel, qc, Qc, pos = _workspaces(max_stencil, x.shape[0])
    row_w = np.empty(max_stencil)        # a blended row's inner part
    r = 0
    nnz = 0
    for i in range(n_owned):
        row_kind = row_type[i]
        if row_kind == NONE:
            continue
        row_particle[r] = i
        used_type[i] = row_kind
        if row_kind == DIRICHLET:
            cols[nnz] = row_of[i]
            vals[nnz] = 1.0
            rhs[r] = p_dirichlet[i]
            dlink[r] = True
            nnz += 1
            r += 1
            indptr[r] = nnz
            continue
        nc = _stencil(i, nbr_ptr, nbr_idx, cand, acc)
        b = 0.0
        scale = 1.0
        if row_kind == NEUMANN:
            if _neumann_row(i, cand, nc, x, row_type, normal, h, kernel, acc):
                b = wall_rhs[i]
                scale = dx if equilibrate else 1.0
            else:
                row_kind = INTERP
                counts[COUNT_NEUMANN_TO_INTERP] += 1
                _clear(acc, nc)
        if row_kind == INNER:
            order_i = min(order, ORDER_LINEAR) if low_order[i] else order
            src = _inner_row(i, cand, nc, x, vol, R, ustar, h, kernel, order_i, ntheta, acc, F,
                             M, a, Mp, rel, qc, Qc, counts, nodal_centre, bias_corrected)
            if _unhealthy(acc, nc, nodal_centre):
                # its pressure is interpolated from the neighbours instead
                row_kind = INTERP
                counts[COUNT_INNER_TO_INTERP] += 1
                _clear(acc, nc)
            else:
                Ri = R[i]
                b = gamma * (rho0 - rho_star[i]) * Ri * Ri / (4.0 * dt * dt) \
                    + div_weight * rho0 / dt * src
                w = blend[i]
                if w < 1.0:
                    # -R^2/(4 dx^2) p_i is p_i itself once scaled by -4 dx^2/R^2
                    counts[COUNT_SHEET_BLENDED] += 1
                    c = (1.0 - w) * Ri * Ri / (4.0 * dx * dx)
                    for s in range(nc):
                        row_w[s] = w * acc[s]
                    if blend_order == ORDER_NONE:
                        _clear(acc, nc)
                        acc[0] = 1.0           # the target p_i = 0
                    else:
                        _interp_row(i, cand, nc, x, vol, h, kernel, F, M, a, q, acc, counts,
                                    blend_order)
                    for s in range(nc):
                        acc[s] = row_w[s] - c * acc[s]
                    b *= w
                if equilibrate:
                    scale = -4.0 * dx * dx / (Ri * Ri)
        if row_kind == INTERP:
            _interp_row(i, cand, nc, x, vol, h, kernel, F, M, a, q, acc, counts)
        nnz, b = _merge_columns(i, r, cand, nc, acc, b, scale, row_type, row_of, parent,
                                dummy_value, p_dirichlet, pos, cols, vals, nnz, dlink)
        rhs[r] = b * scale
        used_type[i] = row_kind
        r += 1
        indptr[r] = nnz
    return indptr, cols[:nnz].copy(), vals[:nnz].copy(), rhs, row_particle, dlink, counts


@njit(cache=True)
def classify_and_radius(x, kind, free_surface, nbr_ptr, nbr_idx, h, r_factor, r_min, r_max,
                        min_fluid_neumann, waterline, row_type, R):
    """Row kind and Rankine radius of every particle in one pass over the neighbour lists.

    kind: FLUID, WALL or DUMMY (particles.py). Fluid: DIRICHLET if on the free surface, else
    INNER, with R_i = r_factor * (mean distance to its 6 nearest neighbours) clamped to
    [r_min, r_max] and to the distance to the nearest wall particle (x, h, r_min, r_max and R
    in m). Wall: DIRICHLET when dry (no fluid within 2h) or, with ``waterline``, at the water
    line (its nearest fluid neighbour is a free-surface particle), INTERP with fewer than
    min_fluid_neumann fluid neighbours, else NEUMANN. Dummy: NONE. R_i = 0 for walls and
    dummies."""
    best = np.empty(6)
    support2 = (2.0 * h) ** 2
    for i in range(x.shape[0]):
        R[i] = 0.0
        kind_i = kind[i]
        if kind_i == DUMMY:
            row_type[i] = NONE
            continue
        n_fluid = 0
        m = 0
        dwall = np.inf
        d2_fluid = np.inf
        nearest_free = False
        for s in range(nbr_ptr[i], nbr_ptr[i + 1]):
            j = nbr_idx[s]
            d2 = (x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2
            if kind_i == WALL:
                if kind[j] == FLUID and d2 < support2:
                    n_fluid += 1
                    if d2 < d2_fluid:
                        d2_fluid = d2
                        nearest_free = free_surface[j]
                continue
            d = math.sqrt(d2)
            if kind[j] == WALL and d < dwall:
                dwall = d
            m = insert_smallest(best, m, 6, d)
        if kind_i == WALL:
            # at or above the water line (its nearest fluid particle is on the free surface) a
            # wall particle is in air: p = 0, like the surface itself
            if n_fluid == 0 or (waterline and nearest_free):
                row_type[i] = DIRICHLET
            else:
                row_type[i] = INTERP if n_fluid < min_fluid_neumann else NEUMANN
            continue
        row_type[i] = DIRICHLET if free_surface[i] else INNER
        acc = 0.0
        for t in range(m):
            acc += best[t]
        r = r_factor * acc / m if m > 0 else r_max
        R[i] = min(max(r, r_min), r_max, dwall)
