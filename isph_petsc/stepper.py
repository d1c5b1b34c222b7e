"""The projection step (isph_r_method.md 1, 5) as a list of named stages built from the scene.

One step from (r^n, u^n) with time step dt:
  viscosity      nu lap u^n (Morris form) at r^n              only when nu > 0
  predict        u* = u^n + dt (g + nu lap u^n), r* = r^n + dt u* (fluid); walls u* = U^n + dt g
  neighbours     CSR lists at r* (radius R_i + 2h)
  density        rho*_i = sum_j m_j W_ij at r*
  free_surface   the scene's detector at r*                    only when the surface can change
  pressure_rows  Rankine rows with the mixed source (gamma), Neumann walls, Dirichlet surface
  petsc_assembly / ksp_solve   PETSc AIJ + KSP (warm-started from p^n)
  correct        u^{n+1} = u* - (dt/rho0) grad p (kernel-gradient corrected, at r*),
                 r^{n+1} = r^n + dt/2 (u^n + u^{n+1})
  wall_guard     keeps fluid at least dx/2 off the wall line   only when the scene has walls
  shift          Lind et al. shifting with free-surface correction   only when enabled
  probes         the case's probes                             only when the case has some
The viscous term uses the previous step's neighbour lists (built at r*_{n-1}, within a skin of
R_i of r^n): one neighbour search per step instead of two. Every stage is timed by name.
"""
import math
import time
from collections import OrderedDict

import numpy as np

from .free_surface import make_detector
from .kernels.free_surface import near_surface
from .kernels import rankine
from .kernels.gradients import (MIN_CORRECTION_DET, corrected_gradient, mls_gradient,
                                summation_density, viscous_acceleration)
from .kernels.neighbours import count_outside
from .kernels.probes import fluid_components
from .kernels.walls import free_slip_velocity
from .kernels.shifting import shifting_displacement, velocity_change_of_shift, wall_guard
from .kernels.sph import KERNEL_IDS
from .parallel import Decomposition, largest_component
from .particles import DUMMY, FLUID, WALL
from .kernels.neighbours import neighbour_csr
from .pressure_system import assemble_pressure_system, pressure_of_particles


class StageTimer:
    def __init__(self):
        self.totals = OrderedDict()

    def add(self, name, seconds):
        self.totals[name] = self.totals.get(name, 0.0) + seconds

    def as_dict(self):
        return {k: round(v, 6) for k, v in self.totals.items()}


class ProbeContext:
    """What probes may use at the end of a step: particles (owned first, then ghosts), lists,
    h, kernel id, dx, the decomposition (reductions over ranks) and the main body of the flow
    (computed once per step on first use; collective). ``owned`` masks this rank's particles:
    a probe sums or maximises over them and reduces over the ranks, so that every rank returns
    the same value."""

    def __init__(self, ps, nbr, h, kernel, dx, time=0.0, decomp=None):
        self.ps, self.nbr, self.h, self.kernel, self.dx = ps, nbr, h, kernel, dx
        self.time = time
        self.decomp = decomp or Decomposition(None, 0.0)
        self.owned = ps.owned_mask()
        self._body = None

    @property
    def body(self):
        if self._body is None:
            fl = self.ps.kind == FLUID
            root = fluid_components(self.ps.x, fl, self.nbr[0], self.nbr[1], 1.5 * self.dx)
            self._body = largest_component(self.decomp, root, self.ps.gid, fl, self.owned)
        return self._body


class Stepper:
    """Advances the scene's particles; ``stages`` lists what one step does for this scene."""

    def __init__(self, scene, solver, timer, free_surface=None, decomp=None):
        self.scene = scene
        self.solver = solver
        self.timer = timer
        # a serial run is one rank of the same code: its decomposition sends nothing
        self.decomp = decomp or Decomposition(None, 0.0)
        ps = scene.particles
        self.h = scene.numerics.h(scene.dx)
        self.kernel = KERNEL_IDS[scene.numerics.kernel]
        self.detector = make_detector(free_surface or scene.free_surface)
        self.g = np.asarray(scene.gravity, float)
        # the same on every rank (the stage list must be): from the scene's global counts
        self.has_walls = bool(self.decomp.allmax(int(np.any(ps.kind == WALL))))
        self.nbr = None
        self.nbr_x = None
        self.warm_start = False
        self.x_wall0 = ps.x.copy()
        self.runaway_box = self._runaway_box(ps)
        self.sweep_corner_gid = None
        if scene.sweep is not None:
            self.sweep_corner_gid = int(scene.sweep[0])
        self._masks()
        self.last_system = None
        self.last_stats = None
        self.step_info = {}
        self.probe_values = {}
        self.bad_stage = None
        self.stages = self.stage_list()

    def _runaway_box(self, ps):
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
            d = self.decomp
            x0 = d.allmin(float(ps.x[:, 0].min()) if len(ps) else math.inf)
            x1 = d.allmax(float(ps.x[:, 0].max()) if len(ps) else -math.inf)
            y0 = d.allmin(float(ps.x[:, 1].min()) if len(ps) else math.inf)
            y1 = d.allmax(float(ps.x[:, 1].max()) if len(ps) else -math.inf)
        w = max(x1 - x0, y1 - y0, self.scene.dx)
        return (x0 - w, x1 + w, y0 - w, y1 + w)

    def stage_list(self):
        s = self.scene
        out = []
        if s.nu > 0.0:
            out.append("viscosity")
        out.append("predict")
        if self.wall_groups:
            out.append("move_walls")
        out += ["neighbours", "density"]
        if self.detector.changes:
            out.append("free_surface")
        out += ["pressure_rows", "petsc_assembly", "ksp_solve", "correct"]
        if self.has_walls:
            out.append("wall_guard")
        if s.shifting > 0.0:
            out.append("shift")
        if s.probes:
            out.append("probes")
        return out

    def _check(self, stage, *arrays):
        """Remembers ``stage`` if it is the first to leave a non-finite value. Whole arrays are
        checked (no masked copies on the hot path): wall and dummy entries are finite by
        construction, so a NaN or Inf found is the fluid's."""
        if self.bad_stage is None and not all(np.isfinite(a).all() for a in arrays):
            self.bad_stage = stage

    def save_state(self):
        """Everything a step changes, so that the step can be taken again (one rank: a
        distributed step also moves particles between ranks)."""
        ps = self.scene.particles
        return {"particles": ps.take(np.arange(len(ps))), "rho_star": self.rho_star.copy(),
                "attrs": {k: getattr(self, k) for k in self._STEP_ATTRS},
                "laws": [law.warm_state() if hasattr(law, "warm_state") else None
                         for _, law in self.wall_groups]}

    def restore_state(self, saved):
        """Back to ``save_state``'s moment; ``saved`` stays valid for another restore."""
        saved_ps = saved["particles"]
        self.scene.particles = saved_ps.take(np.arange(len(saved_ps)))
        self.rho_star = saved["rho_star"].copy()
        for k, v in saved["attrs"].items():
            setattr(self, k, v)
        for (_, law), w in zip(self.wall_groups, saved["laws"]):
            if w is not None:
                law.set_warm_state(w)

    # attributes a step replaces (never changes in place), restored by reference
    _STEP_ATTRS = ("nbr", "nbr_x", "last_system", "last_stats", "warm_start", "step_info",
                   "probe_values")

    def _timed(self, name, t0):
        t1 = time.perf_counter()
        self.timer.add(name, t1 - t0)
        return t1

    def _lists(self, ps, x=None):
        """Neighbour lists at x (default: the current positions), remembered with those
        positions (a checkpoint stores them, so a restarted step sees the same lists)."""
        self.nbr_x = (ps.x if x is None else x).copy()
        return neighbour_csr(self.nbr_x, self.scene.numerics.stencil_radius(self.scene.dx))

    def resume(self, x_lists):
        """State after a restart: the lists of the interrupted step (at x_lists) and a warm
        start from the saved pressure, as the uninterrupted run would have."""
        self.nbr = self._lists(self.scene.particles, x_lists)
        self.warm_start = True

    def _masks(self):
        """Per-particle masks of the current local particle set (after a rebuild)."""
        s, ps = self.scene, self.scene.particles
        self.fluid = ps.kind == FLUID
        faces = ps.face_normals
        self.plain_walls = (ps.kind == WALL) & np.all(faces[:, 0] == faces[:, 1], axis=1)
        self.rho_star = np.full(len(ps), s.rho0)
        # moving wall groups: (particle mask, motion law); scene masks are over global ids
        self.wall_groups = [(np.asarray(mask, bool)[ps.gid] & ~self.fluid, law)
                            for mask, law in (s.wall_motion or ())]
        if self.sweep_corner_gid is not None:
            self.sweepable = np.asarray(s.sweep[1], bool)[ps.gid] & ~self.fluid

    def redistribute(self, **arrays):
        """Migrates particles to their new owners and rebuilds the ghosts (collective; nothing
        on one rank). ``arrays``: per-particle arrays that travel with the particles; returned
        in the new local order."""
        if self.decomp.size == 1:
            return arrays
        t = time.perf_counter()
        arrays["x_wall0"] = self.x_wall0
        ps, ex = self.decomp.rebuild(self.scene.particles, arrays)
        self.scene.particles = ps
        self.x_wall0 = ex.pop("x_wall0")
        self._masks()
        self._timed("halo", t)
        return ex

    def halo(self, *arrays):
        """Ghost copies of per-particle arrays refreshed from their owners (collective)."""
        if self.decomp.size == 1:
            return
        t = time.perf_counter()
        self.decomp.update(*arrays)
        self._timed("halo", t)

    # ------------------------------------------------------------------ pieces
    def sweep(self):
        """Fixed wall and dummy particles that a moving corner (a piston's foot on the bed) has
        passed, x < x_corner + dx/2, become dummies of that corner: p_d = p_c + (x_d - x_c).G_c
        with the corner's two-face gradient, the offset updated as the corner moves. They
        never return (a piston stroke is one-way). Without this, bed particles behind the
        piston keep Neumann rows coupled to the fluid through the piston and the corner
        pressure blows up (measured: 96 kPa against 2.5 kPa hydrostatic at t = 0.32 s)."""
        ps = self.scene.particles
        loc = np.flatnonzero(ps.gid == self.sweep_corner_gid)
        if loc.size == 0:       # the foot is neither owned nor a ghost here: nothing near it
            return
        c = int(loc[0])
        xc = ps.x[c]
        new = (self.sweepable & ~((ps.kind == DUMMY) & (ps.parent == c))
               & (ps.x[:, 0] < xc[0] + 0.5 * self.scene.dx))
        if new.any():
            ps.kind[new] = DUMMY
            ps.parent[new] = c
            self.plain_walls[new] = False
        hidden = self.sweepable & (ps.parent == c)
        ps.offset[hidden] = ps.x[hidden] - xc

    def _density_and_surface(self, t, x_density=None):
        s, ps = self.scene, self.scene.particles
        summation_density(ps.x if x_density is None else x_density, ps.vol, s.rho0, self.nbr[0],
                          self.nbr[1], self.h, self.kernel, self.rho_star)
        t = self._timed("density", t)
        self.halo(self.rho_star)
        t = time.perf_counter()
        if self.detector.changes:
            ps.free_surface[:] = self.detector(ps, self.nbr, self.rho_star, s.rho0, self.h,
                                               s.numerics.kernel)
            t = self._timed("free_surface", t)
            self.halo(ps.free_surface)
            t = time.perf_counter()
        return t

    def _solve(self, t, ustar, wall_vel, dt, gamma, where, rho_src=None, low_order=None):
        s, ps = self.scene, self.scene.particles
        system = assemble_pressure_system(ps, self.nbr, s.numerics, s.dx, s.rho0, ustar, wall_vel,
                                          self.rho_star if rho_src is None else rho_src, dt,
                                          gamma=gamma, low_order=low_order, decomp=self.decomp)
        t = self._timed("pressure_rows", t)
        warm = self.last_system is not None or self.warm_start
        x0 = ps.p[system.row_particle] if warm else None
        sol, stats = self.solver.solve(system.indptr, system.cols, system.vals, system.rhs,
                                       system.row_start, system.n_global, x0=x0, where=where)
        self.timer.add("petsc_assembly", stats.setup_time_s)
        t = self._timed("ksp_solve", t + stats.setup_time_s)
        ps.p[:] = pressure_of_particles(ps, system, sol)
        # fluid Dirichlet rows are the free surface, but not a particle pinned to make a block
        # without a Dirichlet row regular: in a sealed full tank it is inside the water, and
        # flagged as surface it would stay pinned under the fixed detector and bend the
        # shifting and the density term around it. (A lone droplet is such a block of one row:
        # pinned at p = 0 every step; the mixed detector flags it as a splash particle anyway.)
        ps.free_surface[:] = ((system.row_type == rankine.DIRICHLET) & self.fluid
                              & ~system.pinned_mask)
        self.halo(ps.p, ps.free_surface)
        self.last_system = system
        self.last_stats = stats
        return time.perf_counter()

    def sample_probes(self, t, time_now=0.0):
        ctx = ProbeContext(self.scene.particles, self.nbr, self.h, self.kernel, self.scene.dx,
                           time_now, self.decomp)
        self.probe_values = {k: float(f(ctx)) for k, f in self.scene.probes.items()}
        return self._timed("probes", t)

    def drop_fluid_outside(self, box):
        """Removes fluid particles outside box = (xmin, xmax, ymin, ymax), e.g. spray thrown
        over a wall; returns how many (the volume probe shows the loss)."""
        ps = self.scene.particles
        x = ps.x
        out = self.fluid & ((x[:, 0] < box[0]) | (x[:, 0] > box[1]) | (x[:, 1] < box[2]) |
                            (x[:, 1] > box[3]))
        if self.decomp.size > 1:
            # owned particles only; the ghosts of removed ones go with the rebuild (collective)
            out[ps.n_owned:] = False
            n = int(self.decomp.allsum(int(np.count_nonzero(out))))
            if n:
                keep = np.flatnonzero(~out[: ps.n_owned])
                self.scene.particles = ps.take(keep)          # owned only: no ghosts left
                self.x_wall0 = self.x_wall0[keep]
                if self.last_system is not None:
                    rt = self.redistribute(row_type=self.last_system.row_type[keep])
                    self.last_system.row_type = rt["row_type"]
                else:
                    self.redistribute()
                self.nbr = self._lists(self.scene.particles)
            return n
        n = int(np.count_nonzero(out))
        if n:
            keep = np.flatnonzero(~out)
            self.scene.particles = ps = ps.take(keep)
            self.fluid = ps.kind == FLUID
            self.plain_walls = self.plain_walls[keep]
            self.wall_groups = [(m[keep], law) for m, law in self.wall_groups]
            self.x_wall0 = self.x_wall0[keep]
            if self.sweep_corner_gid is not None:
                self.sweepable = self.sweepable[keep]
            self.rho_star = self.rho_star[keep]
            self.nbr = self._lists(ps)
            if self.last_system is not None:      # per-particle diagnostics follow the particles
                self.last_system.row_type = self.last_system.row_type[keep]
        return n

    # ------------------------------------------------------------------ t = 0
    def initial_solve(self):
        """Pressure of the initial configuration at rest: u* = g dt, walls at rest, so the
        Neumann data are n.grad p = rho0 n.g, the divergence source vanishes and the density
        term is not used (gamma = 0): the hydrostatic field, whatever dt is."""
        s, ps = self.scene, self.scene.particles
        t = time.perf_counter()
        if self.sweep_corner_gid is not None:
            self.sweep()
            self.redistribute()         # swept dummies join their parent's rank
            ps = self.scene.particles
        self.nbr = self._lists(ps)
        t = self._timed("neighbours", t)
        t = self._density_and_surface(t)
        dt = 1.0
        ustar = np.tile(self.g * dt, (len(ps), 1))
        t = self._solve(t, ustar, np.zeros((len(ps), 2)), dt, 0.0, "at t = 0 ")
        if s.probes:
            self.sample_probes(t)
        return self.last_stats

    # ------------------------------------------------------------------ one step
    def advance(self, dt, step, time_now):
        """One projection step from t = time_now to time_now + dt (collective). Sets
        ``bad_stage``: the first stage that left a non-finite value on this rank, or None (the
        runner reduces it over the ranks)."""
        s, ps = self.scene, self.scene.particles
        fl = self.fluid
        self.bad_stage = None
        t = time.perf_counter()
        x_n = ps.x.copy()
        u_n = ps.u.copy()
        acc = np.zeros((len(ps), 2))
        acc[:] = self.g
        if s.body_force is not None:
            # a frame acceleration (tank frame of a moving tank), at mid-step
            acc += np.asarray(s.body_force(time_now + 0.5 * dt), float)
        if s.nu > 0.0:
            visc = np.zeros((len(ps), 2))
            viscous_acceleration(ps.x, ps.vol, ps.u, fl, self.nbr[0], self.nbr[1], self.h,
                                 self.kernel, s.nu, visc)
            acc[fl] += visc[fl]
            self._check("viscosity", visc)
            t = self._timed("viscosity", t)
        ustar = ps.u + dt * acc           # fluid; walls: U^n + dt g (Neumann data, design 3)
        d = ps.kind == DUMMY
        ustar[d] = ustar[ps.parent[d]]
        ps.x[fl] = x_n[fl] + dt * ustar[fl]
        self._check("predict", ustar)
        # a backstop for a velocity that ran away without moving the particle far yet (the
        # end-of-step check below catches the step that throws one): stop here on every rank
        # if any rank found one, before the neighbour search; the runner reports it
        if self.bad_stage is None and count_outside(ps.x, ps.kind, FLUID, *self.runaway_box):
            self.bad_stage = "runaway"
        if self.decomp.allmax(int(self.bad_stage is not None)):
            if self.bad_stage is None:
                self.bad_stage = "elsewhere"
            return self.last_stats
        wall_vel = np.zeros((len(ps), 2))   # U^{n+1}; zero for fixed walls
        t = self._timed("predict", t)
        if self.wall_groups:
            # rigid wall groups (walls and their dummies) to their t^{n+1} position and velocity
            for m, law in self.wall_groups:
                X, U, _ = law.state(time_now + dt)
                ps.x[m] = self.x_wall0[m] + X
                wall_vel[m] = U
            if self.sweep_corner_gid is not None:
                self.sweep()
                d = ps.kind == DUMMY
                ustar[d] = ustar[ps.parent[d]]
            t = self._timed("move_walls", t)
        if self.decomp.size > 1:
            # owners by the predicted positions; the step's arrays travel with the particles
            ex = self.redistribute(x_n=x_n, u_n=u_n, ustar=ustar, wall_vel=wall_vel)
            ps, fl = self.scene.particles, self.fluid
            x_n, u_n, ustar, wall_vel = ex["x_n"], ex["u_n"], ex["ustar"], ex["wall_vel"]
            d = ps.kind == DUMMY
            t = time.perf_counter()
        self.nbr = self._lists(ps)
        t = self._timed("neighbours", t)
        # rho* at the predicted positions of all particles: walls and dummies advanced by
        # dt u*_w like the fluid, the same u*_w = U^n + dt g that gives the Neumann data. With the
        # walls left in place the fluid would look compressed against the bed by g dt^2 (2.9 %
        # in the bottom row of still water at dx = 0.025 m), a bias the density term then acts on
        xd = ps.x.copy()
        nf = ~fl
        xd[nf] += dt * (ustar[nf] - wall_vel[nf])     # walls already at t^{n+1}
        t = self._density_and_surface(t, xd)
        # the density term only where the kernel support is complete: next to the free surface
        # rho* is biased low by the truncated kernel (not by compression), and that bias would
        # drive a spurious flow (still water, Ny = 20, 1 s: max pressure error 1.5e-3 -> 5.2e-4
        # rho g h and spurious speed 5.0e-4 -> 3.5e-5 m/s with this mask)
        near = np.zeros(len(ps), bool)
        near_surface(ps.x, ps.kind, ps.free_surface, self.nbr[0], self.nbr[1], 2.0 * self.h,
                     near)
        self.halo(near)
        rho_src = np.where(near, s.rho0, self.rho_star)
        if self.has_walls and s.free_slip:
            # walls lend the fluid's tangential u* to the source interpolation (free slip); the
            # normal part, and so the Neumann data, stay the wall's own
            ustar_src = np.empty_like(ustar)
            free_slip_velocity(ps.x, self.plain_walls, ps.vol, ps.kind, ps.normal, ustar,
                               self.nbr[0], self.nbr[1], self.h, self.kernel, ustar_src)
            ustar_src[d] = ustar_src[ps.parent[d]]
            self.halo(ustar_src)
        else:
            ustar_src = ustar
        # rows whose support the free surface truncates use linear MLS: quadratic fits there
        # extrapolate with weights of both signs, the rows lose their diagonal dominance and a
        # checkerboard pressure mode of tens of kPa grows under a crowded surface (measured,
        # Faltinsen sloshing at ny 26: the first spike at 0.81 s with quadratic rows there)
        t = self._solve(t, ustar_src, wall_vel, dt, s.gamma,
                        f"at step {step}, t = {time_now + dt:.6g} s, ", rho_src,
                        low_order=near if s.numerics.surface_linear else None)
        self._check("pressure", ps.p)
        grad = np.zeros((len(ps), 2))
        nbad = np.zeros(1, np.int64)
        pg = np.maximum(ps.p, 0.0) if s.clamp_negative_pressure else ps.p
        if s.gradient == "mls":
            fb = np.zeros(len(ps), bool)
            mls_gradient(ps.x, ps.vol, pg, fl, self.nbr[0], self.nbr[1], self.h, self.kernel,
                         grad, fb)
            rows = fb
        else:
            rows = fl
        if rows.any():
            corrected_gradient(ps.x, ps.vol, pg, rows, self.nbr[0], self.nbr[1], self.h,
                               self.kernel, grad, nbad, ps.n_owned)
        ps.u[fl] = ustar[fl] - (dt / s.rho0) * grad[fl]
        ps.x[fl] = x_n[fl] + 0.5 * dt * (u_n[fl] + ps.u[fl])
        for m, _ in self.wall_groups:
            ps.u[m] = wall_vel[m]          # the walls' U^{n+1} is next step's U^n
        self._check("correct", ps.u, ps.x)
        t = self._timed("correct", t)
        info = {"uncorrected_gradients": int(nbad[0])}
        if self.has_walls:
            info["wall_guard_moves"] = int(wall_guard(ps.x, ps.u, ps.kind, ps.normal, wall_vel,
                                                      self.nbr[0], self.nbr[1], 0.5 * s.dx,
                                                      ps.n_owned))
            self._check("wall_guard", ps.u, ps.x)
            t = self._timed("wall_guard", t)
        self.halo(ps.x, ps.u)       # shifting and the probes read the neighbours' new state
        t = time.perf_counter()
        if s.shifting > 0.0:
            shift = np.zeros((len(ps), 2))
            speed = np.sqrt((ps.u ** 2).sum(axis=1))
            info["shift_capped"] = int(shifting_displacement(
                ps.x, ps.vol, ps.kind, speed, ps.free_surface, self.nbr[0], self.nbr[1], self.h,
                self.kernel, s.shifting, dt, s.dx, 0.2 * s.dx, shift, ps.n_owned))
            # carry the velocity with the shift: u += (dr . grad) u
            du = np.zeros((len(ps), 2))
            info["shift_velocity_limited"] = int(velocity_change_of_shift(
                ps.x, ps.vol, ps.u, shift, fl, ps.kind, self.nbr[0], self.nbr[1], self.h,
                self.kernel, MIN_CORRECTION_DET, du, ps.n_owned))
            ps.u[fl] += du[fl]
            ps.x[fl] += shift[fl]
            self._check("shift", ps.u, ps.x)
            t = self._timed("shift", t)
            self.halo(ps.x, ps.u)
            t = time.perf_counter()
        # compressibility measure: rho*/rho0 - 1 of owned fluid particles with a complete support
        dec = self.decomp
        sel = fl & ps.owned_mask() & ~near
        f = self.rho_star[sel] / s.rho0 - 1.0
        n_in = dec.allsum(int(f.size))
        ss = dec.allsum(float(np.sum(f * f)))
        info["density_error_rms"] = float(np.sqrt(ss / n_in)) if n_in else 0.0
        info["density_error_max"] = float(dec.allmax(float(np.abs(f).max()) if f.size else 0.0))
        if dec.size > 1:      # this step's correction counts (owned only) over the ranks, at once
            keys = [k for k in ("uncorrected_gradients", "wall_guard_moves", "shift_capped",
                                "shift_velocity_limited") if k in info]
            tot = dec.allsum(np.array([info[k] for k in keys], np.int64))
            info.update({k: int(v) for k, v in zip(keys, tot)})
        # a particle this step's correction or shift threw outside the widened domain: the
        # step is reported (check_finite reduces bad_stage over the ranks) and a retry with
        # --retry-half-dt takes this step again, not the next one
        if self.bad_stage is None and count_outside(ps.x, ps.kind, FLUID, *self.runaway_box):
            self.bad_stage = "thrown"
        self.step_info = info
        if s.probes:
            self.sample_probes(t, time_now + dt)
        return self.last_stats
