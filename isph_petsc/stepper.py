"""A step is a list of named stages, built from what the scene needs.

Today's stage list is the pressure solve of a configuration (the hydrostatic initialisation of
every case, and the still-water test itself): neighbours -> pressure_rows -> petsc_assembly ->
ksp_solve (then probes and output, timed by the runner). The projection stages (predict, density, free surface, correct, move walls) join this
list when the time stepper lands; each stage is timed by name in ``timings``.
"""
import time
from collections import OrderedDict

import numpy as np

from .kernels import rankine
from .particles import FLUID
from .pressure_system import assemble_pressure_system, neighbours, pressure_of_particles


class StageTimer:
    def __init__(self):
        self.totals = OrderedDict()

    def add(self, name, seconds):
        self.totals[name] = self.totals.get(name, 0.0) + seconds

    def as_dict(self):
        return {k: round(v, 6) for k, v in self.totals.items()}


class PressureStep:
    """Solves the pressure of the scene's current configuration.

    For the initial (hydrostatic) solve the velocity is zero, so the prediction is u* = g dt for
    every particle and walls are at rest: the Neumann data become n.grad p = rho0 n.g, the
    divergence source vanishes and the density term is not used (gamma = 0), whatever dt is.
    """

    def __init__(self, scene, solver, timer):
        self.scene = scene
        self.solver = solver
        self.timer = timer
        self.last_system = None

    def hydrostatic_solve(self):
        s, ps = self.scene, self.scene.particles
        t0 = time.perf_counter()
        nbr = neighbours(ps, s.numerics, s.dx)
        t1 = time.perf_counter()
        self.timer.add("neighbours", t1 - t0)
        dt = 1.0
        ustar = np.tile(np.asarray(s.gravity, float) * dt, (len(ps), 1))
        wall_vel = np.zeros((len(ps), 2))
        system = assemble_pressure_system(ps, nbr, s.numerics, s.dx, s.rho0, ustar, wall_vel,
                                          np.full(len(ps), s.rho0), dt, gamma=0.0)
        t2 = time.perf_counter()
        self.timer.add("pressure_rows", t2 - t1)
        sol, stats = self.solver.solve(system.indptr, system.cols, system.vals, system.rhs,
                                       system.row_start, system.n_global, where="at t = 0 ")
        t3 = time.perf_counter()
        self.timer.add("petsc_assembly", stats.setup_time_s)
        self.timer.add("ksp_solve", t3 - t2 - stats.setup_time_s)
        ps.p[:] = pressure_of_particles(ps, system, sol)
        # fluid Dirichlet rows (the free surface, plus any particle pinned in a singular block)
        ps.free_surface[:] = (system.row_type == rankine.DIRICHLET) & (ps.kind == FLUID)
        self.last_system = system
        return stats
