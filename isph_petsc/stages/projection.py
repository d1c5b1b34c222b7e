"""The projection proper: the pressure equation's source, its solve, and the correction of the
velocity and position with the pressure gradient."""
import time

import numpy as np

from ..kernels import rankine
from ..kernels.free_surface import near_surface
from ..kernels.gradients import (corrected_divergence, corrected_gradient, mls_gradient,
                                 symmetric_gradient)
from ..kernels.walls import free_slip_velocity
from ..kernels.mls import MLS_ORDERS
from ..particles import DUMMY
from ..pressure_system import assemble_pressure_system, pressure_of_particles
from .base import Stage


class PressureSource(Stage):
    """What the Rankine rows' source reads: the density term only where the kernel support is
    complete (``near``: within 2h of the free surface rho* is biased low by the truncated
    kernel, not by compression, and that bias would drive a spurious flow: still water, Ny =
    20, 1 s: max pressure error 1.5e-3 -> 5.2e-4 rho g h and spurious speed 5.0e-4 -> 3.5e-5
    m/s with this mask), and with free slip the walls' u* with the fluid's tangential part
    (the normal part, and so the Neumann data, stay the wall's own). Its diagnostics are the
    compressibility measure rho*/rho0 - 1 of the owned fluid with a complete support."""
    name = "pressure_source"
    needs = ("rho_star", "free_surface", "rho")
    makes = ("near", "rho_src", "ustar_src")
    # writes near, rho_src and ustar_src, each valid on the ghosts as it is made (near and
    # ustar_src refreshed at once, rho_src made from fresh near and rho*): nothing left stale
    likely_cause = "a non-finite density or predicted velocity"

    def run(self, step):
        """The near-surface mask, rho_src and the free-slip u*, refreshed on the ghosts."""
        particles, state, arrays, stepper = step.particles, step.state, step.arrays, step.stepper
        near = np.zeros(len(particles), bool)
        near_surface(particles.x, particles.kind, particles.free_surface, state.nbr[0],
                     state.nbr[1], 2.0 * stepper.h, near)
        arrays["near"] = near
        step.halo("near")
        ustar = arrays["ustar"]
        arrays["ustar_src"] = source_velocity(step, ustar)
        if arrays["ustar_src"] is not ustar:
            step.halo("ustar_src")
        if step.scene.density_estimator == "continuity":
            arrays["rho_src"] = continuity_prediction(step, arrays["ustar_src"])
            step.halo("rho_src")
        elif step.scene.density_estimator == "continuity-rankine":
            # rho^n itself: the source's divergence part has weight 1 (divergence_weight)
            arrays["rho_src"] = np.where(state.fluid, particles.rho, step.scene.rho0)
        else:
            arrays["rho_src"] = np.where(near, step.scene.rho0, state.rho_star)

    def diagnostics(self, step):
        """density_error_rms and density_error_max: rho*/rho0 - 1 of the owned fluid with a
        complete support."""
        particles, state, decomp = step.particles, step.state, step.decomp
        rho0 = step.scene.rho0
        complete = state.fluid & particles.owned_mask() & ~step.arrays["near"]
        return relative_error_norms(decomp, "density_error",
                                    state.rho_star[complete] / rho0 - 1.0)


def relative_error_norms(decomp, name, error):
    """{name_rms, name_max}: the RMS and the largest |error| over the owned entries given, on
    all ranks (collective; 0 where no rank has any)."""
    n_in = decomp.allsum(int(error.size))
    squares = decomp.allsum(float(np.sum(error * error)))
    return {f"{name}_rms": float(np.sqrt(squares / n_in)) if n_in else 0.0,
            f"{name}_max": float(decomp.allmax(float(np.abs(error).max())
                                               if error.size else 0.0))}


def continuity_prediction(step, ustar_src):
    """--density-estimator continuity: the density each fluid particle would have at r* by the
    discrete continuity equation, rho^n exp(-dt div u*) with the corrected divergence of the
    source's own u* (walls with their Neumann data) at r*, on the owned particles (the caller
    refreshes the ghosts); rho0 on walls and dummies. It reads no bias from disorder nor from a
    truncated support (kernels.gradients.corrected_divergence is exact for a linear u), so the
    near-surface band needs no mask, and the mixed source's gamma D u* and the predicted part of
    gamma (rho0 - rho*) cancel up to the two divergences' difference: what the density term
    then restores is rho^n's own error, the compression the steps so far have accumulated.
    With --density-term position it is rho^n itself: the velocity solve takes all of D u*."""
    particles, state, stepper = step.particles, step.state, step.stepper
    rows = state.fluid & particles.owned_mask()
    if step.scene.density_term == "position":
        # the velocity solve takes all of D u* (its gamma is 0), so psi restores rho^n's error
        return np.where(rows, particles.rho, step.scene.rho0)
    div = np.zeros(len(particles))
    corrected_divergence(particles.x, particles.vol, ustar_src, rows, state.nbr[0],
                         state.nbr[1], stepper.h, stepper.kernel, div)
    return np.where(rows, particles.rho * np.exp(-step.dt * div), step.scene.rho0)


class Continuity(Stage):
    """--density-estimator continuity or continuity-rankine: carries each fluid particle's
    density [kg/m^3] over the step by the discrete continuity equation, rho^{n+1} = rho^n
    exp(-dt div u_bar), with u_bar = (u^n + u^{n+1})/2 the velocity that moved it (Correct's
    trapezoid, plus dr/dt of --density-term position's displacement dr) and the divergence at
    r*, the solve's positions and lists: kernel-corrected (continuity), or the Rankine rows'
    own on the inner rows (continuity-rankine, kernels.rankine.rankine_divergence). Walls take
    the mean of their two velocities, with free slip their tangential part from the fluid
    (source_velocity). The free surface (p = 0 rows, whose divergence nothing holds), the band
    within 2h of it (``near``) and, with continuity-rankine, every row that is not inner are
    reset to rho0 every step. The shift and the wall guard move particles without changing
    this density: it is a field sampled by the particles, uniform where the water is
    incompressible, not a particle's share of the area. Its diagnostics are
    continuity_error_rms / _max, rho/rho0 - 1 of the owned fluid."""
    name = "continuity"
    needs = ("u", "near")
    makes = ("u_bar",)
    writes = ("rho",)
    likely_cause = ("a velocity whose divergence overflows the carried density, exp(-dt div u): a "
                    "fluid particle thrown by the correction or the shift, or a non-finite "
                    "velocity after the correction")

    @classmethod
    def applies(cls, scene, stepper):
        """With --density-estimator continuity or continuity-rankine."""
        return scene.carries_density

    def run(self, step):
        """rho^{n+1} of the owned fluid (the ghosts are refreshed when a stage needs them)."""
        particles, state, arrays, stepper = step.particles, step.state, step.arrays, step.stepper
        u_bar = 0.5 * (arrays["u_n"] + particles.u)
        if "density_shift" in arrays:     # --density-term position moved the fluid too
            u_bar[state.fluid] += arrays["density_shift"][state.fluid] / step.dt
        arrays["u_bar"] = source_velocity(step, u_bar, arrays["x_star"])
        if arrays["u_bar"] is not u_bar:
            step.halo("u_bar")      # a ghost wall's free-slip value lacks the fluid beyond it
        u_bar = arrays["u_bar"]
        rows = state.fluid & particles.owned_mask()
        div = np.zeros(len(particles))
        reset = particles.free_surface | arrays["near"]
        if step.scene.density_estimator == "continuity-rankine":
            # the pressure equation's own divergence, at its rows, radii and lists: only the
            # inner rows have one, the others (surface, interpolated) take rho0
            system, scene = state.last_system, step.scene
            low = (arrays["near"] if scene.numerics.surface_linear
                   else np.zeros(len(particles), bool))
            rankine.rankine_divergence(particles.n_owned, arrays["x_star"], particles.vol,
                                       system.row_type, system.R, u_bar, u_bar, state.nbr[0],
                                       state.nbr[1], stepper.h, stepper.kernel,
                                       MLS_ORDERS[scene.numerics.mls], scene.numerics.n_theta,
                                       low, div, div)
            reset = reset | (system.row_type != rankine.INNER)
        else:
            corrected_divergence(arrays["x_star"], particles.vol, u_bar, rows, state.nbr[0],
                                 state.nbr[1], stepper.h, stepper.kernel, div)
        with np.errstate(over="ignore"):   # an overflow is this stage's failure (non-finite rho)
            particles.rho[rows] *= np.exp(-step.dt * div[rows])
        # the free surface's rows are p = 0, so nothing holds its divergence: its density is
        # the water's own, rho0 (carried along instead, it ran to 22 rho0 in splash particles
        # of dam break b at 20x40 by t* 1.8 and took that into the interior). The band within
        # 2h of it likewise (the mask the summation estimator uses): in thin sheets the
        # divergence is unreliable there (dam break b, 20x40, dt* 0.004, carried in the band:
        # 23-53 % rms in the band after the impact, 18 % rms in the deep fluid by t* 5.6)
        particles.rho[rows & reset] = step.scene.rho0

    def diagnostics(self, step):
        """continuity_error_rms and continuity_error_max: rho/rho0 - 1 of the owned fluid."""
        particles, state = step.particles, step.state
        owned = state.fluid & particles.owned_mask()
        return relative_error_norms(step.decomp, "continuity_error",
                                    particles.rho[owned] / step.scene.rho0 - 1.0)


def divergence_weight(scene):
    """The weight of the divergence part D u* in the inner rows' source: the seed's 1 - gamma,
    or 1 with --density-estimator continuity-rankine, whose rho^n (unlike rho* at r*) has no
    predicted part -dt D u* for the density part to make up: the source is then
    rho0/dt D u* + gamma (rho0 - rho^n)/dt^2, and u^{n+1} is asked for the divergence
    gamma (rho^n/rho0 - 1)/dt, which restores gamma of the carried error per step."""
    if scene.density_estimator == "continuity-rankine":
        return 1.0
    return 1.0 - source_gamma(scene)


def source_gamma(scene):
    """The density term's weight in the pressure solve's mixed source: the scene's gamma, or 0
    with --density-term position (the density part is then solved apart, density_potential)."""
    return 0.0 if scene.density_term == "position" else scene.gamma


def source_velocity(step, ustar, x=None):
    """The u* the Rankine rows' source interpolates: with walls and free slip the walls lend
    the fluid's tangential part (kernels.walls.free_slip_velocity, at x, default the particles'
    positions; dummies copy their parent), otherwise ``ustar`` itself (the same array). Linear
    in ustar (bench/projection_spectrum.py builds the projection's map with it)."""
    particles, state, stepper = step.particles, step.state, step.stepper
    if not (stepper.has_walls and step.scene.free_slip):
        return ustar
    out = np.empty_like(ustar)
    free_slip_velocity(particles.x if x is None else x, state.plain_walls, particles.vol,
                       particles.kind, particles.normal, ustar, state.nbr[0], state.nbr[1],
                       stepper.h, stepper.kernel, out)
    dummy = particles.kind == DUMMY
    out[dummy] = out[particles.parent[dummy]]
    return out


class PressureSolve(Stage):
    """The Rankine rows with the mixed source (gamma), Neumann walls and a Dirichlet surface,
    assembled into a PETSc AIJ matrix and solved by KSP (warm-started from p^n). Rows whose
    support the free surface truncates use linear MLS when the numerics ask for it: quadratic
    fits there extrapolate with weights of both signs, the rows lose their diagonal dominance
    and a checkerboard pressure mode of tens of kPa grows under a crowded surface (measured,
    Faltinsen sloshing at ny 26: the first spike at 0.81 s with quadratic rows there)."""
    name = "pressure"
    needs = ("rho_src", "ustar_src", "free_surface")
    makes = ("psi",)
    writes = ("p", "free_surface")
    likely_cause = ("a non-finite source term (velocities of the previous step) or an empty or "
                    "singular row in the pressure matrix")
    timed_by_itself = True

    @classmethod
    def timing_names(cls):
        """Its three sub-stages: the rows, the PETSc assembly and the KSP solve."""
        return ("pressure_rows", "petsc_assembly", "ksp_solve")

    def run(self, step):
        """Solves for p with the step's source and wall data (and, with --density-term
        position, the density potential psi apart)."""
        arrays, scene = step.arrays, step.scene
        low_order = arrays["near"] if scene.numerics.surface_linear else None
        solve_pressure(step, arrays["ustar_src"], arrays["wall_vel"], source_gamma(scene),
                       arrays["rho_src"], low_order, divergence_weight(scene))
        if scene.density_term == "position" and scene.gamma > 0.0:
            density_potential(step, scene.gamma, arrays["rho_src"])


def density_potential(step, gamma, rho_src):
    """--density-term position: psi [Pa] from the last pressure system's matrix with the
    density part of the mixed source alone, gamma (rho0 - rho*) R^2 / (4 dt^2) on the inner
    rows (the pressure solve then takes the divergence part with weight 1, not the mixed
    source's 1 - gamma: both differ from the seed's form), with zero Neumann data, psi = 0 on
    the free surface and dummies = their parent. Correct moves the
    fluid by dr = -(dt^2/rho0) grad psi, which does what the density term does to the density
    (restores gamma of its error per step) without changing any velocity: dr is independent of
    dt and its energy is potential only (booked as de_density). Sets step.arrays["psi"],
    refreshed on the ghosts, and the step's psi_iterations, psi_krylov_failures and
    psi_direct_fallbacks (collective)."""
    particles, state, stepper, scene = step.particles, step.state, step.stepper, step.scene
    system = state.last_system
    rows = system.row_particle
    inner = system.row_type[rows] == rankine.INNER
    radius = np.where(inner, system.R[rows], 1.0)
    b = gamma * (scene.rho0 - rho_src[rows]) * radius * radius / (4.0 * step.dt * step.dt)
    if scene.numerics.equilibrate:
        b = b * (-4.0 * scene.dx * scene.dx / (radius * radius))
    rhs = np.where(inner, b, 0.0)
    t = time.perf_counter()
    solution, stats = stepper.solver.solve(system.indptr, system.cols, system.vals, rhs,
                                           system.row_start, system.n_global, where=step.where)
    stepper.timer.add("petsc_assembly", stats.setup_time_s)
    step.timed("ksp_solve", t + stats.setup_time_s)
    # its own record (the step's solver counters are the pressure solve's)
    step.info.update(psi_iterations=int(stats.iterations),
                     psi_krylov_failures=int(not stats.krylov_converged),
                     psi_direct_fallbacks=int(stats.direct_fallback))
    psi = np.zeros(len(particles))
    psi[rows] = solution
    dummies = np.flatnonzero(particles.kind[: particles.n_owned] == DUMMY)
    psi[dummies] = psi[particles.parent[dummies]]
    step.arrays["psi"] = psi
    step.halo("psi")


def solve_pressure(step, ustar, wall_vel, gamma, rho_src, low_order=None, div_weight=None):
    """Assembles and solves the pressure system of the step's particles; the pressures [Pa] go
    to the particles and the Dirichlet rows of the fluid become its free surface. The system
    and the solve's statistics are kept in the state (last_system, last_stats)."""
    particles, state, stepper, scene = step.particles, step.state, step.stepper, step.scene
    t = time.perf_counter()
    system = assemble_pressure_system(particles, state.nbr, scene.numerics, scene.dx, scene.rho0,
                                      ustar, wall_vel, rho_src, step.dt, gamma=gamma,
                                      low_order=low_order, decomp=step.decomp,
                                      div_weight=div_weight)
    t = step.timed("pressure_rows", t)
    warm = state.last_system is not None or state.warm_start
    x0 = particles.p[system.row_particle] if warm else None
    solution, stats = stepper.solver.solve(system.indptr, system.cols, system.vals, system.rhs,
                                           system.row_start, system.n_global, x0=x0,
                                           where=step.where)
    stepper.timer.add("petsc_assembly", stats.setup_time_s)
    step.timed("ksp_solve", t + stats.setup_time_s)
    particles.p[:] = pressure_of_particles(particles, system, solution)
    # fluid Dirichlet rows are the free surface, but not a particle pinned to make a block
    # without a Dirichlet row regular: in a sealed full tank it is inside the water, and
    # flagged as surface it would stay pinned under the fixed detector and bend the shifting
    # and the density term around it. (A lone droplet is such a block of one row: pinned at
    # p = 0 every step; the mixed detector flags it as a splash particle anyway.)
    particles.free_surface[:] = ((system.row_type == rankine.DIRICHLET) & state.fluid
                          & ~system.pinned_mask)
    state.last_system = system
    state.last_stats = stats


class Correct(Stage):
    """u^{n+1} = u* - (dt/rho0) grad p (kernel-gradient corrected, at r*; or MLS with the
    corrected gradient where the MLS fit falls back; or the pairwise-symmetric form, the
    negative adjoint of the difference divergence), r^{n+1} = r^n + dt/2 (u^n + u^{n+1});
    moving walls take U^{n+1}. Counts the gradients taken uncorrected (near-singular
    correction matrix)."""
    name = "correct"
    needs = ("p",)
    makes = ("x_star",)
    counts = ("uncorrected_gradients",)
    writes = ("u", "x")
    likely_cause = ("a pressure gradient over a degenerate neighbourhood (a particle thrown out "
                    "of the fluid, or a collapsed pair) or a time step too large for the flow")

    def run(self, step):
        """Projects u* with the pressure gradient and moves the fluid; counts
        uncorrected_gradients."""
        particles, state, arrays = step.particles, step.state, step.arrays
        stepper, scene = step.stepper, step.scene
        fluid, dt = state.fluid, step.dt
        grad = np.zeros((len(particles), 2))
        uncorrected = np.zeros(1, np.int64)
        p_grad = np.maximum(particles.p, 0.0) if scene.clamp_negative_pressure else particles.p
        if scene.gradient == "symmetric":
            symmetric_gradient(particles.x, particles.vol, p_grad, fluid, state.nbr[0],
                               state.nbr[1], stepper.h, stepper.kernel, grad)
            rows = np.zeros(len(particles), bool)
        elif scene.gradient == "mls":
            fallback = np.zeros(len(particles), bool)
            mls_gradient(particles.x, particles.vol, p_grad, fluid, state.nbr[0], state.nbr[1],
                         stepper.h, stepper.kernel, grad, fallback)
            rows = fallback
        else:
            rows = fluid
        if rows.any():
            corrected_gradient(particles.x, particles.vol, p_grad, rows, state.nbr[0],
                               state.nbr[1], stepper.h, stepper.kernel, grad, uncorrected,
                               particles.n_owned)
        if "psi" in arrays:          # --density-term position: the displacement, at r* too
            grad_psi = np.zeros((len(particles), 2))
            corrected_gradient(particles.x, particles.vol, arrays["psi"], fluid, state.nbr[0],
                               state.nbr[1], stepper.h, stepper.kernel, grad_psi,
                               np.zeros(1, np.int64), particles.n_owned)
            arrays["density_shift"] = -(dt * dt / scene.rho0) * grad_psi
        if scene.check_projection or scene.carries_density:
            arrays["x_star"] = particles.x.copy()     # the solve's positions, for the check
        particles.u[fluid] = arrays["ustar"][fluid] - (dt / scene.rho0) * grad[fluid]
        particles.x[fluid] = (arrays["x_n"][fluid]
                              + 0.5 * dt * (arrays["u_n"][fluid] + particles.u[fluid]))
        if "density_shift" in arrays:
            particles.x[fluid] += arrays["density_shift"][fluid]
        for mask, _ in state.wall_groups:
            particles.u[mask] = arrays["wall_vel"][mask]   # the walls' U^{n+1} is next step's U^n
        step.count("uncorrected_gradients", int(uncorrected[0]))


class ProjectionCheck(Stage):
    """--check-projection (a diagnostic): the pressure equation's own discrete divergence D
    (kernels.rankine.rankine_divergence, the velocity part of the inner rows' source) of the
    source's u* and of u^{n+1}, both at the solve's positions r* with its rows, radii and
    neighbour lists. Where the correction's gradient G matched the rows (D G = the Rankine
    Laplacian), u^{n+1} would have exactly the divergence the mixed source asks for,
    target = (1 - w) D u* - gamma (rho0 - rho*) / (rho0 dt) (0 with gamma = 0; w the
    divergence_weight, 1 - gamma in the seed's source); what is left,
    D u^{n+1} - target, the next step's source sees again. Per step, RMS over the owned inner
    rows [1/s]: div_star_rms, div_new_rms, div_target_rms, and div_ratio =
    |D u^{n+1} - target| / |D u*| (0 for an exact projection; meaningless where D u* itself
    is rounding, as in the first step from rest)."""
    name = "projection_check"
    needs = ("u",)
    likely_cause = "a non-finite velocity after the correction"

    @classmethod
    def applies(cls, scene, stepper):
        """With --check-projection."""
        return scene.check_projection

    def run(self, step):
        """Computes both divergences and the target; keeps their norms for diagnostics."""
        particles, state, arrays, stepper, scene = (step.particles, step.state, step.arrays,
                                                    step.stepper, step.scene)
        system = state.last_system
        n, owned = len(particles), particles.n_owned
        d_star, d_new = np.zeros(n), np.zeros(n)
        low = arrays["near"] if scene.numerics.surface_linear else np.zeros(n, bool)
        # u^{n+1} on the fluid; walls and dummies keep the values the source used (their
        # velocities are boundary data, not projected)
        u_new = arrays["ustar_src"].copy()
        u_new[state.fluid] = particles.u[state.fluid]
        rankine.rankine_divergence(owned, arrays["x_star"], particles.vol, system.row_type,
                                   system.R, arrays["ustar_src"], u_new, state.nbr[0],
                                   state.nbr[1], stepper.h, stepper.kernel,
                                   MLS_ORDERS[scene.numerics.mls], scene.numerics.n_theta, low,
                                   d_star, d_new)
        inner = np.flatnonzero(system.row_type[:owned] == rankine.INNER)
        gamma = source_gamma(scene)
        target = ((1.0 - divergence_weight(scene)) * d_star[inner]
                  - gamma * (scene.rho0 - arrays["rho_src"][inner]) / (scene.rho0 * step.dt))
        sums = step.decomp.allsum(np.array([np.sum(d_star[inner] ** 2),
                                            np.sum(d_new[inner] ** 2), np.sum(target ** 2),
                                            np.sum((d_new[inner] - target) ** 2),
                                            float(inner.size)]))
        rms = np.sqrt(sums[:4] / max(sums[4], 1.0))
        self.values = {"div_star_rms": float(rms[0]), "div_new_rms": float(rms[1]),
                       "div_target_rms": float(rms[2]),
                       "div_ratio": float(rms[3] / rms[0]) if rms[0] > 0 else 0.0}

    def diagnostics(self, step):
        """div_star_rms, div_new_rms, div_target_rms [1/s] and div_ratio of the step."""
        return dict(self.values)
