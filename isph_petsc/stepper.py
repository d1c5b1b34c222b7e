"""The stepper: advances the particles by the scene's list of stages (isph_petsc/stages), owns
the run's changing state (StepState) and the halo bookkeeping between stages.

One step from (r^n, u^n) with time step dt (each stage only when the scene needs it):
  viscosity      nu lap u^n (Morris form) at r^n
  predict        u* = u^n + dt (g + nu lap u^n), r* = r^n + dt u* (fluid); walls u* = U^n + dt g
  move_walls     moving wall groups to t^{n+1}; a sweeping corner (piston foot)
  redistribute   several ranks: particles to their owners by r*, ghosts rebuilt
  neighbours     CSR lists at r* (radius R_i + 2h)
  density        rho*_i = sum_j m_j W_ij at r*
  free_surface   the scene's detector at r*
  pressure_source / pressure   the Rankine rows' source, rows, PETSc AIJ + KSP (warm start)
  correct        u^{n+1} = u* - (dt/rho0) grad p, r^{n+1} = r^n + dt/2 (u^n + u^{n+1})
  wall_guard     keeps fluid at least dx/2 off the wall line
  shift          Lind et al. shifting with free-surface correction
  domain_check   a particle thrown out of the widened domain fails the step
  probes         the case's probes
  remove_lost    fluid that left the scene's domain is removed
The viscous term uses the previous step's neighbour lists (built at r*_{n-1}, within a skin of
R_i of r^n): one neighbour search per step instead of two. Every stage is timed by name.
Ghost copies: a stage declares the fields it reads on the ghosts (``needs``) and those it
changes (``writes``); the stepper refreshes a needed field only if an earlier stage changed it,
and every changed field at the end of the step, so that a step ends with consistent ghosts.
"""
import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from .energy import StepBudget
from .free_surface import make_detector
from .kernels.gradients import summation_density
from .kernels.neighbours import neighbour_csr
from .kernels.sph import KERNEL_IDS
from .parallel import Decomposition
from .particles import FLUID, WALL
from .stages import PARTICLE_FIELDS, Step, failure_causes, stages_for
from .stages.checks import ProbeContext
from .stages.fields import density_at, detect
from .stages.projection import solve_pressure

GHOST_FIELDS = PARTICLE_FIELDS + ("rho_star",)   # fields that outlive a step on the ghosts


@dataclass
class StepState:
    """What a run changes from step to step, owned by the Stepper: the local particles (owned
    first, then ghosts), rho* [kg/m^3], the neighbour lists and the positions they were built
    at, the last pressure system and solve, the moving walls' start positions and the masks
    derived from the particle set. Save, restore and checkpoint work on it."""
    particles: Any
    rho_star: np.ndarray = None
    x_wall0: np.ndarray = None            # where each particle's wall group starts (law X = 0)
    nbr: Optional[tuple] = None
    nbr_x: Optional[np.ndarray] = None
    last_system: Any = None
    last_stats: Any = None
    warm_start: bool = False
    step_info: dict = field(default_factory=dict)
    probe_values: dict = field(default_factory=dict)
    bad_stage: Optional[str] = None
    # derived from the particle set (Stepper.masks, after every rebuild)
    fluid: np.ndarray = None
    plain_walls: np.ndarray = None
    wall_groups: list = field(default_factory=list)   # [(particle mask, WallGroup)]
    sweepable: np.ndarray = None


class StateView:
    """A read-only attribute of the Stepper that shows the StepState field of the same name."""

    def __init__(self, doc):
        self.__doc__ = doc

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, stepper, owner=None):
        return self if stepper is None else getattr(stepper.state, self.name)

    def __set__(self, stepper, value):
        raise AttributeError(f"Stepper.{self.name} is read-only: the stepper owns its state")


class Stepper:
    """Advances the particles of ``scene`` (a description it never changes) by the scene's
    stage list; ``particles`` and ``x_wall0`` are the local start (default the scene's own,
    on one rank). Only its methods and read-only properties are for other modules."""

    def __init__(self, scene, solver, timer, free_surface=None, decomp=None, particles=None,
                 x_wall0=None):
        self.scene = scene
        self.solver = solver
        self.timer = timer
        # a serial run is one rank of the same code: its decomposition sends nothing
        self.decomp = decomp or Decomposition(None, 0.0)
        particles = scene.particles if particles is None else particles
        self.h = scene.numerics.h(scene.dx)
        self.kernel = KERNEL_IDS[scene.numerics.kernel]
        self.detector = make_detector(free_surface or scene.free_surface)
        self.g = np.asarray(scene.gravity, float)
        # the same on every rank (the stage list must be): from the scene's global counts
        self.has_walls = bool(self.decomp.allmax(int(np.any(particles.kind == WALL))))
        if scene.carries_density:
            rho = particles.rho[particles.kind == FLUID]
            if not np.all(np.isfinite(rho) & (rho > 0.0)):
                raise ValueError("--density-estimator continuity carries each fluid particle's "
                                 "density, but this scene's particles have a zero or non-finite "
                                 "density: build them with rho = rho0 (geometry.lattice_fill)")
        self.state = StepState(particles=particles,
                               x_wall0=particles.x.copy() if x_wall0 is None else x_wall0)
        self.masks()
        self.runaway_box = self._runaway_box(particles)
        self._stale = set()
        self.stage_objects = stages_for(scene, self)
        self.causes = failure_causes(self.stage_objects)

    # ------------------------------------------------------------------ read-only views
    @property
    def stages(self):
        """The names the scene's stages are timed under, in step order."""
        return [n for s in self.stage_objects for n in s.timing_names()]

    # the StepState fields other modules may read (never set: the stepper owns the state)
    particles = StateView("The current local particle set (owned first, then ghosts).")
    fluid = StateView("Mask of the fluid particles of ``particles``.")
    last_system = StateView("The last pressure system assembled (row kinds, counters).")
    probe_values = StateView("{probe name: value} sampled at the end of the last step (or "
                             "solve).")
    step_info = StateView("The last step's /steps entries (counters over all ranks, density "
                          "error).")
    bad_stage = StateView("The first failure name this rank met in the last step, or None.")
    nbr_x = StateView("The positions [m] the current neighbour lists were built at.")

    def _runaway_box(self, particles):
        """(xmin, xmax, ymin, ymax): the scene's domain (or the box of all its particles),
        widened by its own size on every side. A fluid particle outside it has moved further
        in one step than any flow of the scene can carry it: the step has blown up. Checked at
        the end of every step ('thrown') and on the predicted positions before the neighbour
        search ('runaway'), whose cell grid spans all particles and would try to allocate a
        grid reaching out to such a particle. Without a domain the box comes from the
        particles the stepper starts with (a restarted run's, walls included)."""
        if self.scene.domain is not None:
            x0, x1, y0, y1 = (float(v) for v in self.scene.domain)
        else:
            decomp, x = self.decomp, particles.x
            x0 = decomp.allmin(float(x[:, 0].min()) if len(particles) else math.inf)
            x1 = decomp.allmax(float(x[:, 0].max()) if len(particles) else -math.inf)
            y0 = decomp.allmin(float(x[:, 1].min()) if len(particles) else math.inf)
            y1 = decomp.allmax(float(x[:, 1].max()) if len(particles) else -math.inf)
        width = max(x1 - x0, y1 - y0, self.scene.dx)
        return (x0 - width, x1 + width, y0 - width, y1 + width)

    # ------------------------------------------------------------------ state
    def save_state(self):
        """Everything a step changes, so that the step can be taken again (one rank: a
        distributed step also moves particles between ranks)."""
        state = self.state
        particles = state.particles
        return {"state": dataclasses.replace(state),
                "particles": particles.take(np.arange(len(particles))),
                "rho_star": state.rho_star.copy(),
                "laws": [group.warm_state() for _, group in state.wall_groups]}

    def restore_state(self, saved):
        """Back to ``save_state``'s moment; ``saved`` stays valid for another restore. The
        fields a step replaces are restored by reference, the particles and rho* by copy."""
        kept = saved["state"]
        saved_particles = saved["particles"]
        self.state = dataclasses.replace(
            kept, particles=saved_particles.take(np.arange(len(saved_particles))))
        self.masks()
        self.state.rho_star = saved["rho_star"].copy()
        self._stale = set()
        for (_, group), warm in zip(self.state.wall_groups, saved["laws"]):
            group.set_warm_state(warm)

    def lists(self, particles, x=None):
        """Neighbour lists at x (default: the current positions), remembered with those
        positions (a checkpoint stores them, so a restarted step sees the same lists)."""
        self.state.nbr_x = (particles.x if x is None else x).copy()
        return neighbour_csr(self.state.nbr_x, self.scene.numerics.stencil_radius(self.scene.dx))

    def resume(self, x_lists):
        """State after a restart: the lists of the interrupted step (at x_lists) and a warm
        start from the saved pressure, as the uninterrupted run would have."""
        self.state.nbr = self.lists(self.state.particles, x_lists)
        self.state.warm_start = True

    def masks(self):
        """Per-particle masks of the current local particle set (after a rebuild)."""
        scene, state = self.scene, self.state
        particles = state.particles
        state.fluid = particles.kind == FLUID
        faces = particles.face_normals
        state.plain_walls = (particles.kind == WALL) & np.all(faces[:, 0] == faces[:, 1], axis=1)
        state.rho_star = np.full(len(particles), scene.rho0)
        # moving wall groups: (local particle mask, boundaries.WallGroup)
        state.wall_groups = [(group.local_mask(particles, state.fluid), group)
                             for group in scene.wall_groups]
        if scene.sweep is not None:
            state.sweepable = scene.sweep.local_mask(particles, state.fluid)

    def redistribute(self, **arrays):
        """Migrates particles to their new owners and rebuilds the ghosts (collective; nothing
        on one rank). ``arrays``: per-particle arrays that travel with the particles; returned
        in the new local order."""
        if self.decomp.size == 1:
            return arrays
        state = self.state
        arrays["x_wall0"] = state.x_wall0
        state.particles, moved = self.decomp.rebuild(state.particles, arrays)
        state.x_wall0 = moved.pop("x_wall0")
        self.masks()
        self._stale = set()            # every ghost is a fresh copy of its owner
        return moved

    def refresh(self, names, step):
        """Ghost copies of the named fields of ``step`` refreshed from their owners now
        (collective)."""
        names = list(names)
        step.refreshed.update(names)
        self._stale.difference_update(names)
        if self.decomp.size == 1 or not names:
            return
        t = time.perf_counter()
        self.decomp.update(*[step.field(n) for n in names])
        self.timer.add("halo", time.perf_counter() - t)

    # ------------------------------------------------------------------ pieces
    def sweep(self):
        """The scene's sweeping corner (boundaries.SweepingCorner) on the current particles."""
        state = self.state
        self.scene.sweep.sweep(state.particles, state.sweepable, state.plain_walls, self.scene.dx)

    def snapshot_density(self):
        """The density [kg/m^3] a snapshot shows: the carried density with
        --density-estimator continuity[-rankine], otherwise the kernel sum at the particles'
        current positions (walls and dummies included; lists of radius 2h built for it, the
        step's own are at r*). Not collective: each rank's owned particles see its ghosts,
        fresh at the end of a step."""
        particles = self.state.particles
        if self.scene.carries_density:
            return particles.rho
        nbr = neighbour_csr(particles.x, 2.0 * self.h)
        out = np.empty(len(particles))
        summation_density(particles.x, particles.vol, self.scene.rho0, nbr[0], nbr[1], self.h,
                          self.kernel, out)
        return out

    def sample_probes(self, time_now=0.0):
        """The scene's probes on the current state (collective), kept as probe_values."""
        state = self.state
        context = ProbeContext(state.particles, state.nbr, self.h, self.kernel, self.scene.dx,
                               time_now, self.decomp)
        state.probe_values = {name: float(probe(context))
                              for name, probe in self.scene.probes.items()}

    def drop_fluid_outside(self, box):
        """Removes fluid particles outside box = (xmin, xmax, ymin, ymax), e.g. spray thrown
        over a wall; returns how many over all ranks (the volume probe shows the loss)."""
        state = self.state
        particles = state.particles
        x = particles.x
        out = state.fluid & ((x[:, 0] < box[0]) | (x[:, 0] > box[1]) | (x[:, 1] < box[2]) |
                             (x[:, 1] > box[3]))
        if self.decomp.size > 1:
            # owned particles only; the ghosts of removed ones go with the rebuild (collective)
            out[particles.n_owned:] = False
            n = int(self.decomp.allsum(int(np.count_nonzero(out))))
            if n:
                keep = np.flatnonzero(~out[: particles.n_owned])
                state.particles = particles.take(keep)      # owned only: no ghosts left
                state.x_wall0 = state.x_wall0[keep]
                if state.last_system is not None:
                    moved = self.redistribute(row_type=state.last_system.row_type[keep])
                    state.last_system.row_type = moved["row_type"]
                else:
                    self.redistribute()
                state.nbr = self.lists(state.particles)
            return n
        n = int(np.count_nonzero(out))
        if n:
            keep = np.flatnonzero(~out)
            state.particles = particles = particles.take(keep)
            state.fluid = particles.kind == FLUID
            state.plain_walls = state.plain_walls[keep]
            state.wall_groups = [(mask[keep], group) for mask, group in state.wall_groups]
            state.x_wall0 = state.x_wall0[keep]
            if self.scene.sweep is not None:
                state.sweepable = state.sweepable[keep]
            state.rho_star = state.rho_star[keep]
            state.nbr = self.lists(particles)
            if state.last_system is not None:   # per-particle diagnostics follow the particles
                state.last_system.row_type = state.last_system.row_type[keep]
        return n

    # ------------------------------------------------------------------ t = 0
    def initial_solve(self):
        """Pressure of the initial configuration at rest: u* = g dt, walls at rest, so the
        Neumann data are n.grad p = rho0 n.g, the divergence source vanishes and the density
        term is not used (gamma = 0): the hydrostatic field, whatever dt is."""
        state = self.state
        t = time.perf_counter()
        if self.scene.sweep is not None:
            self.sweep()
            self.redistribute()         # swept dummies join their parent's rank
        particles = state.particles
        step = Step(self, 1.0, 0, 0.0, where="at t = 0 ")
        state.nbr = self.lists(particles)
        t = step.timed("neighbours", t)
        density_at(step, particles.x)
        step.timed("density", t)
        step.halo("rho_star")
        if self.detector.changes:
            t = time.perf_counter()
            detect(step)
            step.timed("free_surface", t)
            step.halo("free_surface")
        ustar = np.tile(self.g * step.dt, (len(particles), 1))
        solve_pressure(step, ustar, np.zeros((len(particles), 2)), 0.0, state.rho_star)
        step.halo("p", "free_surface")
        if self.scene.probes:
            t = time.perf_counter()
            self.sample_probes()
            step.timed("probes", t)
        return state.last_stats

    # ------------------------------------------------------------------ one step
    def advance(self, dt, number, time_now):
        """One projection step from t = time_now to time_now + dt (collective): the scene's
        stages in order. Sets ``bad_stage``: the first failure this rank met, or None (the
        runner reduces it over the ranks)."""
        state = self.state
        particles = state.particles
        state.bad_stage = None
        step = Step(self, dt, number, time_now,
                    where=f"at step {number}, t = {time_now + dt:.6g} s, ")
        acceleration = np.zeros((len(particles), 2))
        acceleration[:] = self.g
        if self.scene.body_force is not None:
            # a frame acceleration (tank frame of a moving tank), at mid-step
            step.frame_acc = np.asarray(self.scene.body_force(time_now + 0.5 * dt), float)
            acceleration += step.frame_acc
        step.arrays.update(x_n=particles.x.copy(), u_n=particles.u.copy(), acc=acceleration)
        budget = StepBudget(step)
        for stage in self.stage_objects:
            self.refresh([n for n in stage.needs if n in self._stale], step)
            step.refreshed = set()
            step.checked = set()
            t = time.perf_counter()
            stop = stage.run(step)
            if not stage.timed_by_itself:
                step.timed(stage.name, t)
            self._stale.update(n for n in stage.writes if n not in step.refreshed)
            step.check(stage.name, stage.writes)
            step.info.update(stage.diagnostics(step))
            budget.after(stage, step)
            if stop:
                return state.last_stats
        step.info.update(budget.finish(step))
        self.refresh([n for n in GHOST_FIELDS if n in self._stale], step)
        counts = step.counts
        if self.decomp.size > 1 and counts:     # the owned counts over the ranks, at once
            total = self.decomp.allsum(np.array(list(counts.values()), np.int64))
            counts = {k: int(v) for k, v in zip(counts, total)}
        state.step_info = {**counts, **step.info}
        return state.last_stats
