"""The stages that move particles before the pressure solve: viscosity, predict, the walls'
motion and, on several ranks, the migration of particles to their new owners."""
import functools

import numpy as np

from ..kernels.gradients import (fluid_laplacian, laplacian_row_bound, limit_dissipation,
                                 shortest_wave_eigenvalue, viscous_acceleration)
from ..kernels.neighbours import count_outside
from ..kernels.dissipation import (gradient_moment, residual, residual_force,
                                   velocity_gradient)
from ..kernels.sph import KERNEL_IDS
from ..particles import DUMMY, FLUID
from .base import Stage


def dissipation_nu4(scene, decomp):
    """(nu4 [m^4/s], lambda_N [1/m^2]) of --particle-dissipation (Viscosity's docstring): nu4
    from the scene's fluid at t = 0, so the same on every rank and after a restart
    (collective); (0, lambda_N) when it is off."""
    h = scene.numerics.h(scene.dx)
    lam = shortest_wave_eigenvalue(scene.numerics.h_factor, KERNEL_IDS[scene.numerics.kernel])
    lam /= scene.dx ** 2
    if scene.particle_dissipation <= 0.0:
        return 0.0, lam
    y = scene.particles.x[scene.particles.kind == FLUID, 1]
    top = decomp.allmax(float(y.max()) if y.size else -np.inf)
    bottom = decomp.allmin(float(y.min()) if y.size else np.inf)
    c0 = 10.0 * np.sqrt(np.hypot(*scene.gravity) * (top - bottom + scene.dx))
    nu_art = scene.particle_dissipation * h * c0 / 8.0
    return nu_art / abs(lam), lam


@functools.lru_cache(maxsize=None)
def lattice_row_bound(h_factor, kernel, form):
    """B dx^2 on a regular lattice with full supports (h = h_factor dx): the row bound that
    kernels.gradients.limit_dissipation reads for ``form`` (laplacian_row_bound's for
    biharmonic, residual's for residual), at the centre of a 15 x 15 lattice. The limit
    leaves d = nu4 on such a lattice while dt nu4 B^2 <= 1: 1.62 |lambda_N| dx^2 and 3.19
    |lambda_N| dx^2 at h = 1.3 dx."""
    from ..kernels.neighbours import neighbour_csr
    g = np.arange(15, dtype=float)
    x = np.column_stack([a.ravel() for a in np.meshgrid(g, g)])
    vol = np.ones(len(x))
    nbr = neighbour_csr(x, 2.0 * h_factor * 1.0000001)
    fluid = np.ones(len(x), bool)
    args = (fluid, nbr[0], nbr[1], h_factor, kernel)
    bound = np.zeros(len(x))
    if form == "biharmonic":
        laplacian_row_bound(x, vol, fluid, *args, bound)
    else:
        n = len(x)
        u = np.zeros((n, 2))
        cinv, grad, gam = np.zeros((n, 3)), np.zeros((n, 4)), np.zeros(n)
        velocity_gradient(x, vol, u, fluid, *args, cinv, grad, gam)
        residual(x, vol, u, fluid, *args, grad, gam, np.zeros((n, 2)), bound)
    return float(bound[len(x) // 2])


class Viscosity(Stage):
    """nu lap u^n in Morris form at r^n, added to the fluid's acceleration (the previous step's
    neighbour lists, built at r*_{n-1}, within a skin of R_i of r^n); and, with
    --particle-dissipation alpha > 0, the particle-scale dissipation among the fluid (zero
    flux to the walls): -L(d L u^n) with L the Morris Laplacian (--dissipation-form
    biharmonic), or -V^-1 dPhi/du with Phi = 1/2 sum V d |J u|^2, J u the Morris sum of the
    velocity differences less their linear part (residual; kernels.dissipation). d = nu4 =
    nu_art / |lambda_N|, nu_art = alpha h c0 / 8 the delta-SPH family's artificial
    viscosity, c0 = 10 sqrt(|g| H0) with H0 the fluid's height at t = 0, lambda_N L's
    eigenvalue for the lattice's shortest wave (kernels.gradients.shortest_wave_eigenvalue).
    Both conserve momentum and their work, -dt rho sum_i V_i d_i |(L u)_i|^2 (or |J u|^2),
    is never positive; at the lattice's shortest wave they damp at nu_art's rate, at a
    resolved wave k at k^2 / |lambda_N| of it. d_i is lowered below nu4 where the explicit
    step would not resolve it (kernels.gradients.limit_dissipation; counted as
    dissipation_limited): for clustered particles, and everywhere once a fixed step's dt nu4
    B^2 > 1 (lattice_row_bound's B). The residual form's acceleration is scaled down in a
    step where it alone would raise the fluid's kinetic energy (a global guard, counted as
    dissipation_rescaled)."""
    name = "viscosity"
    counts = ("dissipation_limited", "dissipation_rescaled")
    needs = ("u",)
    makes = ("visc",)
    writes = ("visc",)
    likely_cause = ("two particles (nearly) on top of each other, or --nu or "
                    "--particle-dissipation too large for dt")

    def __init__(self):
        self.nu4 = None           # set at the first step, from the scene's particles at t = 0

    @classmethod
    def applies(cls, scene, stepper):
        """When nu > 0 or the particle-scale dissipation is on."""
        return scene.nu > 0.0 or scene.particle_dissipation > 0.0

    def run(self, step):
        """Adds the viscous and particle-scale dissipation's accelerations [m/s^2] to the
        fluid's."""
        particles, state, scene, stepper = step.particles, step.state, step.scene, step.stepper
        fluid = state.fluid
        visc = np.zeros((len(particles), 2))
        if scene.nu > 0.0:
            viscous_acceleration(particles.x, particles.vol, particles.u, fluid, state.nbr[0],
                                 state.nbr[1], stepper.h, stepper.kernel, scene.nu, visc)
        if scene.particle_dissipation > 0.0:
            if self.nu4 is None:
                self.nu4 = dissipation_nu4(scene, step.decomp)[0]
            owned = fluid & particles.owned_mask()
            form = (self._biharmonic if scene.dissipation_form == "biharmonic"
                    else self._residual)
            visc -= form(step, owned, (fluid, state.nbr[0], state.nbr[1], stepper.h,
                                       stepper.kernel))
        step.arrays["acc"][fluid] += visc[fluid]
        step.arrays["visc"] = visc


    def _coefficients(self, step, owned, args, bound):
        """d_i (kernels.gradients.limit_dissipation) from the owned rows' bounds (their
        ghosts refreshed here), the limited ones counted."""
        particles = step.particles
        if step.decomp.size > 1:           # the limit reads the neighbours' row bounds
            step.decomp.update(bound)
        coef = np.zeros(len(particles))
        step.count("dissipation_limited", limit_dissipation(
            particles.x, particles.vol, owned, *args, self.nu4, step.dt, bound, coef))
        return coef

    def _biharmonic(self, step, owned, args):
        """L(d L u) on the owned fluid [m/s^2] (minus the dissipation's acceleration)."""
        particles = step.particles
        bound = np.zeros(len(particles))
        laplacian_row_bound(particles.x, particles.vol, owned, *args, bound)
        coef = self._coefficients(step, owned, args, bound)
        flux = np.zeros((len(particles), 2))
        fluid_laplacian(particles.x, particles.vol, particles.u, owned, *args, flux)
        flux *= coef[:, None]
        if step.decomp.size > 1:           # the second pass reads the ghosts' d L u
            step.decomp.update(flux)
        out = np.zeros((len(particles), 2))
        fluid_laplacian(particles.x, particles.vol, flux, owned, *args, out)
        return out

    def _residual(self, step, owned, args):
        """V^-1 dPhi/du on the owned fluid [m/s^2] (kernels.dissipation), scaled down, over
        the whole fluid, in a step where the explicit update by it alone would raise the
        kinetic energy (the row bound behind d is Gershgorin's for J, not a proof for J'DJ;
        counted as dissipation_rescaled). Where det B_i <= MIN_CORRECTION_DET (thin sheets)
        G_i is the uncorrected sum and J u is not zero for linear flow there."""
        particles, decomp = step.particles, step.decomp
        x, vol, u, n = particles.x, particles.vol, particles.u, len(particles)
        cinv, grad, gam = np.zeros((n, 3)), np.zeros((n, 4)), np.zeros(n)
        velocity_gradient(x, vol, u, owned, *args, cinv, grad, gam)
        if decomp.size > 1:                # the residual reads the neighbours' gradients
            decomp.update(cinv, grad, gam)
        res, bound = np.zeros((n, 2)), np.zeros(n)
        residual(x, vol, u, owned, *args, grad, gam, res, bound)
        coef = self._coefficients(step, owned, args, bound)
        w = res * coef[:, None]
        if decomp.size > 1:
            decomp.update(w)
        q = np.zeros((n, 4))
        gradient_moment(x, vol, w, owned, *args, q)
        if decomp.size > 1:
            decomp.update(q)
        out = np.zeros((n, 2))
        residual_force(x, vol, w, q, cinv, owned, *args, out)
        # the kinetic energy change of u - dt out alone: -dt s1 + dt^2 s2 / 2 (per rho)
        s1, s2 = decomp.allsum(np.array([np.sum(vol[owned, None] * u[owned] * out[owned]),
                                         np.sum(vol[owned, None] * out[owned] ** 2)]))
        dt = step.dt
        if s2 > 0.0 and dt * s2 > 2.0 * s1:
            out *= s1 / (dt * s2)           # the scale that lowers it most: -s1^2 / (2 s2)
            step.count("dissipation_rescaled", 1 if decomp.rank == 0 else 0)
        return out


class Predict(Stage):
    """u* = u^n + dt a (fluid), r* = r^n + dt u*; walls u* = U^n + dt g (their Neumann data);
    dummies copy their parent's u*. Ends the step on every rank if a velocity is non-finite or
    a fluid particle is predicted to leave the widened domain ('runaway'), before the
    neighbour search would try to allocate a cell grid reaching out to it."""
    name = "predict"
    makes = ("ustar", "wall_vel")
    writes = ("ustar", "x")
    likely_cause = ("the velocity was already infinite after the previous step, or a wall law "
                    "returned a non-finite velocity")
    failures = {"runaway": "a fluid particle was predicted to move outside the domain widened "
                           "by its own size in one step: the velocities of the previous step "
                           "had run away"}

    def run(self, step):
        """u* and r*; ends the step on every rank on a non-finite or runaway prediction."""
        particles, state, arrays = step.particles, step.state, step.arrays
        fluid = state.fluid
        ustar = particles.u + step.dt * arrays["acc"]
        dummy = particles.kind == DUMMY
        ustar[dummy] = ustar[particles.parent[dummy]]
        particles.x[fluid] = arrays["x_n"][fluid] + step.dt * ustar[fluid]
        arrays["ustar"] = ustar
        step.check(self.name, ("ustar",))
        if state.bad_stage is None and count_outside(particles.x, particles.kind, FLUID,
                                                  *step.stepper.runaway_box):
            state.bad_stage = "runaway"
        if step.decomp.allmax(int(state.bad_stage is not None)):
            if state.bad_stage is None:
                state.bad_stage = "elsewhere"
            return True
        arrays["wall_vel"] = np.zeros((len(particles), 2))    # U^{n+1}; zero for fixed walls
        return False


class MoveWalls(Stage):
    """Rigid wall groups (walls and their dummies) to their t^{n+1} position and velocity
    U^{n+1} from their motion laws; a sweeping corner turns the fixed particles it passed into
    its dummies (boundaries.SweepingCorner)."""
    name = "move_walls"
    writes = ("x", "wall_vel")
    likely_cause = "a wall motion law returned a non-finite position or velocity"

    @classmethod
    def applies(cls, scene, stepper):
        """When the scene has moving wall groups."""
        return bool(stepper.state.wall_groups)

    def run(self, step):
        """Places every wall group at t + dt and sweeps the corner, if any."""
        particles, state, arrays = step.particles, step.state, step.arrays
        t_next = step.time + step.dt
        for mask, group in state.wall_groups:
            group.place(particles, mask, state.x_wall0, t_next, arrays["wall_vel"])
        if step.scene.sweep is not None:
            step.stepper.sweep()
            dummy = particles.kind == DUMMY
            ustar = arrays["ustar"]
            ustar[dummy] = ustar[particles.parent[dummy]]


class Redistribute(Stage):
    """Several ranks: particles to their owners by the predicted positions, the ghosts rebuilt;
    the step's arrays travel with the particles (collective)."""
    name = "redistribute"
    likely_cause = "a non-finite position reached the decomposition"

    @classmethod
    def applies(cls, scene, stepper):
        """On more than one rank."""
        return stepper.decomp.size > 1

    def run(self, step):
        """Migrates the particles and the step's arrays to their owners."""
        arrays = step.arrays
        moved = step.stepper.redistribute(x_n=arrays["x_n"], u_n=arrays["u_n"],
                                          ustar=arrays["ustar"], wall_vel=arrays["wall_vel"])
        arrays.update(moved)
        arrays.pop("acc", None)
        arrays.pop("visc", None)
