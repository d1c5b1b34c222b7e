"""Manufactured Poisson problem for verifying the Rankine-source rows (isph_r_method.md 2.3, 7).

Unit square, exact p = sin(pi x) sin(pi y). Interior particles carry inner rows; the boundary
row and three layers outside it are Dirichlet particles holding the exact value, so the MLS
supports are complete. The source reaches the rows the way it does in a real step, through a
predicted velocity u* = (dt/rho) grad p_exact (gamma = 0), so the discrete problem is
A p = B(u*) with B the seed's semi-analytical disk integral.
"""
import math

import numpy as np

from .particles import FLUID, ParticleSet
from .pressure_system import assemble_pressure_system, neighbours, pressure_of_particles


def exact(x):
    """The exact pressure sin(pi x) sin(pi y) at the points x (n, 2) (dimensionless here)."""
    return np.sin(math.pi * x[:, 0]) * np.sin(math.pi * x[:, 1])


def exact_gradient(x):
    """The gradient (n, 2) of ``exact`` at the points x (n, 2)."""
    return math.pi * np.column_stack([np.cos(math.pi * x[:, 0]) * np.sin(math.pi * x[:, 1]),
                                      np.sin(math.pi * x[:, 0]) * np.cos(math.pi * x[:, 1])])


def build(n, jitter=0.0, seed=0, layers=3):
    """Particles of the n x n problem (dx = 1/n) with ``layers`` Dirichlet layers outside the
    boundary row, the interior ones jittered by up to jitter dx (random ``seed``): returns
    (ParticleSet, interior mask)."""
    dx = 1.0 / n
    k = np.arange(-layers, n + layers + 1)
    I, J = np.meshgrid(k, k, indexing="xy")
    I, J = I.ravel(), J.ravel()
    x = np.column_stack([I * dx, J * dx]).astype(float)
    interior = (I > 0) & (I < n) & (J > 0) & (J < n)
    if jitter > 0:
        rng = np.random.default_rng(seed)
        x[interior] += rng.uniform(-jitter, jitter, size=(interior.sum(), 2)) * dx
    m = x.shape[0]
    particles = ParticleSet(x=x, kind=np.full(m, FLUID, np.int8), vol=np.full(m, dx * dx),
                            gid=np.arange(m), free_surface=~interior)
    return particles, interior


def solve(n, numerics, solver, jitter=0.0, seed=0, rho=1000.0, dt=1e-3):
    """RMS and max error of the computed pressure over the interior, and the solve stats, for
    the n x n problem with the numerics (a config.Numerics) and a pressure.PressureSolver; rho
    [kg/m^3] and dt [s] only scale the source (the error does not depend on them)."""
    particles, interior = build(n, jitter, seed)
    dx = 1.0 / n
    nbr = neighbours(particles, numerics, dx)
    ustar = dt / rho * exact_gradient(particles.x)
    p_exact = exact(particles.x)
    system = assemble_pressure_system(particles, nbr, numerics, dx, rho, ustar,
                                      np.zeros_like(ustar), np.full(len(particles), rho), dt,
                                      gamma=0.0, p_dirichlet=p_exact)
    solution, stats = solver.solve(system.indptr, system.cols, system.vals, system.rhs, 0,
                                   system.n_rows)
    p = pressure_of_particles(particles, system, solution)
    e = p[interior] - p_exact[interior]
    return float(np.sqrt(np.mean(e ** 2))), float(np.abs(e).max()), stats
