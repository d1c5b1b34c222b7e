"""Builds the Rankine-source pressure system of a particle configuration (no PETSc here).

Glue between the ParticleSet and the numba kernels: classifies rows, sets the Rankine radii
R_i, computes wall Neumann data and dummy elimination values, assembles the equilibrated CSR
rows and checks that every connected block has a Dirichlet row.
"""
from dataclasses import dataclass, field

import numpy as np

from .config import NUMERICS_DEFAULTS
from .kernels import rankine
from .kernels.gradients import correction_eigenvalue
from .kernels.graph import blocks_without_dirichlet, particle_components
from .kernels.mls import (MLS_ORDERS, ORDER_KERNEL, ORDER_LINEAR, ORDER_NONE, ORDER_QUADRATIC,
                          ORDER_SHEPARD)
from .kernels.neighbours import neighbour_csr
from .kernels.sph import KERNEL_IDS, SUPPORT
from .boundaries import boundary_data
from .particles import DUMMY, FLUID

R_CAP = 1.25        # R_i <= r_factor * R_CAP * dx: bounds the stencil radius
R_FLOOR = 0.25      # R_i >= R_FLOOR * dx
MIN_FLUID_NEIGHBOURS_NEUMANN = 3


_D = NUMERICS_DEFAULTS


@dataclass(frozen=True)
class Numerics:
    """Discretisation choices of the pressure equation (isph_r_method.md 2.3-2.4, 5, 8). The
    defaults are config.NUMERICS_DEFAULTS, the command line's too."""
    kernel: str = _D["kernel"]                # cubic | wendland
    h_factor: float = _D["h_factor"]          # smoothing length h / dx
    r_factor: float = _D["r_factor"]          # R_i / (mean distance to the 6 nearest neighbours)
    n_theta: int = _D["n_theta"]              # quadrature points on the Rankine circle
    mls: str = _D["mls"]                      # quadratic | linear | shepard | kernel
    equilibrate: bool = _D["equilibrate"]     # row scaling before the KSP
    centre: str = _D["centre"]                # inner rows' centre term: mls | nodal (p_i)
    surface_linear: bool = _D["surface_linear"]  # rows within 2h of the surface: linear MLS
    # wall particles whose nearest fluid particle is on the free surface (at or above the water
    # line) get p = 0 instead of a Neumann row
    waterline_dirichlet: bool = _D["waterline_dirichlet"]
    # raw | corrected: inner rows' pressure part scaled to their source's Laplacian
    row_bias: str = _D["row_bias"]
    # inner | blended | blended-interp | blended-interp-linear: inner rows in sheets and spray
    # (Marrone's lambda below 0.75) blended towards the free surface's p = 0, or towards the
    # Shepard or linear MLS interpolation of their neighbours (sheet_weights)
    sheet_rows: str = _D["sheet_rows"]

    def h(self, dx):
        """The smoothing length h [m] at spacing dx [m]."""
        return self.h_factor * dx

    def stencil_radius(self, dx):
        """The widest stencil [m]: the kernel support 2h plus the largest Rankine radius."""
        return SUPPORT * self.h(dx) + self.r_factor * R_CAP * dx


@dataclass
class PressureSystem:
    """One assembled pressure system: the CSR rows (this rank's), their right-hand side, the
    particle of each row and the per-particle row kinds, global row ids and Rankine radii, the
    kernel's counts, the dummies' elimination values and the pinned blocks."""
    indptr: np.ndarray
    cols: np.ndarray
    vals: np.ndarray
    rhs: np.ndarray
    row_particle: np.ndarray     # local particle index of each row
    row_type: np.ndarray         # per particle, the row kind assembled (rankine.NONE/INNER/...)
    row_of: np.ndarray           # per particle, global row id (-1 for dummies)
    R: np.ndarray                # Rankine radius per particle (0 where unused)
    mls_counts: dict = field(default_factory=dict)
    dummy_value: np.ndarray = None  # per dummy, p_d - p_parent
    pinned: int = 0              # Dirichlet rows added to otherwise singular blocks
    pinned_mask: np.ndarray = None  # per particle, True where this rank pinned it
    row_start: int = 0
    n_global: int = 0

    @property
    def n_rows(self):
        """The number of rows on this rank."""
        return self.rhs.shape[0]


def neighbours(particles, numerics, dx):
    """CSR neighbour lists within the pressure stencil radius R_i + 2h."""
    return neighbour_csr(particles.x, numerics.stencil_radius(dx))


def global_rows(row_type, n_owned, row_start=0):
    """Global row ids: owned non-dummy particles numbered from row_start in particle order."""
    row_of = np.full(row_type.shape[0], -1, np.int64)
    owned = np.flatnonzero(row_type[:n_owned] != rankine.NONE)
    row_of[owned] = row_start + np.arange(owned.size)
    return row_of


def singular_blocks_distributed(decomp, particles, indptr, cols, row_particle, row_of, dlink):
    """blocks_without_dirichlet over all ranks (collective): the rows of this rank in a global
    connected block of the matrix graph that has no Dirichlet row or link anywhere, and each
    row's block label (the smallest gid in the block)."""
    with_row = np.flatnonzero(row_of >= 0)
    order = np.argsort(row_of[with_row])
    root = particle_components(indptr, cols, row_particle, row_of[with_row][order], with_row[order],
                               len(particles))
    label = decomp.connected_labels(root, particles.gid)
    row_label = label[row_particle]
    labels_with_dirichlet = np.unique(row_label[dlink])
    labels_gathered = decomp.allgather_rows(labels_with_dirichlet.astype(float).reshape(-1, 1))
    global_with_dirichlet = labels_gathered[:, 0].astype(np.int64)
    return ~np.isin(row_label, global_with_dirichlet), row_label


def pin_distributed(decomp, particles, row_type, row_particle, singular, row_label, rho_star,
                    pin_mask):
    """Pins the lowest-density fluid particle of each singular global block (collective):
    every rank proposes its best candidate per block and the owner of the global best pins it
    (and marks it in pin_mask). Returns the number of blocks pinned."""
    proposals = []
    for label in np.unique(row_label[singular]):
        candidates = row_particle[singular & (row_label == label)]
        key = np.where(particles.kind[candidates] == FLUID, rho_star[candidates], np.inf)
        k = int(np.lexsort((particles.gid[candidates], key))[0])
        proposals.append((label, key[k], particles.gid[candidates[k]]))
    table = decomp.allgather_rows(np.array(proposals, float).reshape(-1, 3))
    pinned = 0
    for label in np.unique(table[:, 0]):
        rows = table[table[:, 0] == label]
        best = rows[np.lexsort((rows[:, 2], rows[:, 1]))[0]]
        mine = np.flatnonzero(particles.gid[: particles.n_owned] == int(best[2]))
        if mine.size:
            row_type[mine[0]] = rankine.DIRICHLET
            pin_mask[mine[0]] = True
        pinned += 1
    return pinned


def assemble_pressure_system(particles, nbr, numerics, dx, rho0, ustar, wall_vel, rho_star, dt,
                             gamma, p_dirichlet=None, row_type=None, row_start=0, n_global=None,
                             low_order=None, decomp=None, div_weight=None):
    """The equilibrated pressure system at the particles' current positions.

    ustar: predicted velocity u* (n, 2) [m/s] of every particle (dummies copy their parent's);
    wall_vel: wall velocity U^{n+1} (n, 2) [m/s]; rho_star: summation density (n,) [kg/m^3];
    rho0 [kg/m^3], dt [s], dx [m]; p_dirichlet: prescribed pressure [Pa] of Dirichlet
    particles (default 0); row_type: the row kinds to use (default: classified here);
    low_order: particles whose inner rows use linear MLS at most (default none);
    div_weight: the divergence part's weight in the inner rows' source (default 1 - gamma,
    the seed's mixed source); decomp: the run's Decomposition on more than one rank
    (collective then: the ghosts' row kinds and global row ids come from their owners,
    singular blocks are found globally).
    A connected block without a Dirichlet row is made regular by pinning its lowest-density
    particle to p = 0 (isph_r_method.md 4), and the rows are assembled again.
    """
    distributed = decomp is not None and decomp.size > 1
    row_kind, radius = classify(particles, nbr, numerics, dx, decomp if distributed else None)
    if row_type is None:
        row_type = row_kind
    wall_rhs, dummy_value = boundary_data(particles, ustar, wall_vel, rho0, dt)
    p_given = np.zeros(len(particles)) if p_dirichlet is None else p_dirichlet
    low = np.zeros(len(particles), np.bool_) if low_order is None else low_order
    blend = sheet_weights(particles, nbr, numerics, dx, row_kind)
    pinned = 0
    pin_mask = np.zeros(len(particles), np.bool_)
    for _ in range(2):
        if distributed:
            # this rank's rows are the contiguous block after the lower ranks' rows
            n_local = int(np.count_nonzero(row_type[: particles.n_owned] != rankine.NONE))
            row_start, n_global = decomp.exscan(n_local), decomp.allsum(n_local)
        row_of = global_rows(row_type, particles.n_owned, row_start)
        if distributed:
            decomp.update(row_of)     # ghost columns carry their owner's global row id
        used_type = row_type.copy()
        indptr, cols, vals, rhs, row_particle, dlink, counts = rankine.assemble_rows(
            particles.n_owned, particles.x, particles.vol, row_type, row_of, particles.parent,
            dummy_value, p_given, radius, particles.normal, wall_rhs, ustar, rho_star, nbr[0],
            nbr[1], numerics.h(dx), KERNEL_IDS[numerics.kernel], MLS_ORDERS[numerics.mls],
            numerics.n_theta, gamma, 1.0 - gamma if div_weight is None else div_weight, rho0,
            dt, dx, numerics.equilibrate,
            numerics.centre == "nodal", used_type, low, numerics.row_bias == "corrected", blend,
            SHEET_TARGET_ORDERS[numerics.sheet_rows])
        if distributed:
            singular, root = singular_blocks_distributed(decomp, particles, indptr, cols,
                                                         row_particle, row_of, dlink)
            if not decomp.allmax(int(singular.any())):
                break
            row_type = row_type.copy()
            pinned += pin_distributed(decomp, particles, row_type, row_particle, singular, root,
                                      rho_star, pin_mask)
            decomp.update(row_type)   # the pinned particle is Dirichlet in its ghosts' rows too
            continue
        singular, root = blocks_without_dirichlet(indptr, cols, row_start, dlink)
        if not singular.any():
            break
        row_type = row_type.copy()
        pinned += pin_serial(particles, row_type, row_particle, singular, root, rho_star, pin_mask)
    return PressureSystem(indptr=indptr, cols=cols, vals=vals, rhs=rhs, row_particle=row_particle,
                          row_type=used_type, row_of=row_of, R=radius,
                          mls_counts=row_counts(counts), dummy_value=dummy_value,
                          pinned=pinned, pinned_mask=pin_mask, row_start=row_start,
                          n_global=rhs.shape[0] if n_global is None else n_global)


# Marrone et al. (2010): the kernel-correction matrix's smallest eigenvalue lambda is below 0.2 on
# the free surface and between 0.2 and 0.75 near it (about 0.5 on a flat surface here, 0.9 one
# layer below it, 1 in a full support, 0.83-0.88 one layer below at 30 % jitter)
SHEET_LAMBDA_SURFACE = 0.2
SHEET_LAMBDA_FULL = 0.75
# --sheet-rows: the blended rows' target, as rankine.assemble_rows' blend_order (ORDER_NONE: p = 0;
# "inner" blends nothing, so its entry is never used)
SHEET_TARGET_ORDERS = {"inner": ORDER_NONE, "blended": ORDER_NONE,
                       "blended-interp": ORDER_SHEPARD, "blended-interp-linear": ORDER_LINEAR}


def sheet_weights(particles, nbr, numerics, dx, row_kind):
    """Per particle, the weight w of its inner row against the free surface's p = 0 with
    --sheet-rows other than inner: (lambda - 0.2) / 0.55 clipped to [0, 1] for the owned inner rows,
    lambda Marrone's smallest eigenvalue of the kernel-correction matrix at the particles'
    positions (kernels.gradients.correction_eigenvalue); 1 everywhere with --sheet-rows inner."""
    blend = np.ones(len(particles))
    if numerics.sheet_rows == "inner":
        return blend
    rows = np.zeros(len(particles), np.bool_)
    rows[: particles.n_owned] = row_kind[: particles.n_owned] == rankine.INNER
    lam = np.ones(len(particles))
    correction_eigenvalue(particles.x, particles.vol, rows, nbr[0], nbr[1], numerics.h(dx),
                          KERNEL_IDS[numerics.kernel], lam)
    blend[rows] = np.clip((lam[rows] - SHEET_LAMBDA_SURFACE)
                          / (SHEET_LAMBDA_FULL - SHEET_LAMBDA_SURFACE), 0.0, 1.0)
    return blend


def classify(particles, nbr, numerics, dx, decomp=None):
    """(row kind per particle, Rankine radius R_i [m] per particle) in one numba pass
    (rankine.classify_and_radius); with a decomposition the ghosts take their owners' kinds."""
    row_kind = np.empty(len(particles), np.int8)
    radius = np.empty(len(particles))
    rankine.classify_and_radius(particles.x, particles.kind, particles.free_surface, nbr[0],
                                nbr[1], numerics.h(dx), numerics.r_factor, R_FLOOR * dx,
                                numerics.r_factor * R_CAP * dx,
                                MIN_FLUID_NEIGHBOURS_NEUMANN, numerics.waterline_dirichlet,
                                row_kind, radius)
    if decomp is not None:
        decomp.update(row_kind)        # a ghost's row kind is its owner's (complete lists)
    return row_kind, radius


def pin_serial(particles, row_type, row_particle, singular, root, rho_star, pin_mask):
    """Pins the lowest-density particle of each block without a Dirichlet row (one rank): its
    row becomes Dirichlet, p = 0 (isph_r_method.md 4). Ties go to the lowest gid, as on
    several ranks (pin_distributed). Returns the number of blocks pinned."""
    pinned = 0
    for block in np.unique(root[singular]):
        candidates = row_particle[root == block]
        key = np.where(particles.kind[candidates] == FLUID, rho_star[candidates], np.inf)
        k = candidates[np.lexsort((particles.gid[candidates], key))[0]]
        row_type[k] = rankine.DIRICHLET
        pin_mask[k] = True
        pinned += 1
    return pinned


# the names of the kernel's counts of MLS evaluations by the order used
MLS_COUNTED_ORDERS = {"quadratic": ORDER_QUADRATIC, "linear": ORDER_LINEAR,
                      "shepard": ORDER_SHEPARD, "kernel": ORDER_KERNEL, "no_nodes": ORDER_NONE}


def row_counts(counts):
    """{name: count} of rankine.assemble_rows' counts array: the MLS evaluations by the order
    used, the rows replaced by interpolation rows and the inner rows left without their bias
    correction (this rank's rows)."""
    out = {name: int(counts[rankine.COUNT_ORDER_OFFSET + order])
           for name, order in MLS_COUNTED_ORDERS.items()}
    out["neumann_to_interp"] = int(counts[rankine.COUNT_NEUMANN_TO_INTERP])
    out["inner_to_interp"] = int(counts[rankine.COUNT_INNER_TO_INTERP])
    out["bias_unscaled"] = int(counts[rankine.COUNT_BIAS_UNSCALED])
    out["sheet_blended"] = int(counts[rankine.COUNT_SHEET_BLENDED])
    return out


def pressure_of_particles(particles, system, solution):
    """Per-particle pressure from the solution: unknowns take their value, dummies the
    elimination p_d = p_parent + dummy_value (owned particles; ghosts come from the halo)."""
    p = np.zeros(len(particles))
    p[system.row_particle] = solution
    dummies = np.flatnonzero(particles.kind[: particles.n_owned] == DUMMY)
    p[dummies] = p[particles.parent[dummies]] + system.dummy_value[dummies]
    return p
