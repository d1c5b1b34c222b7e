"""The stages that build what the pressure equation reads at the predicted positions r*: the
neighbour lists, the summation density rho* and the free surface."""
from ..kernels.gradients import summation_density
from .base import Stage


class Neighbours(Stage):
    """CSR neighbour lists at r* (radius R_i + 2h, the widest stencil), remembered with those
    positions (a checkpoint stores them, so a restarted step sees the same lists)."""
    name = "neighbours"
    likely_cause = "non-finite predicted positions"

    def run(self, step):
        """Builds the CSR lists at the predicted positions."""
        step.state.nbr = step.stepper.lists(step.particles)


class Density(Stage):
    """rho*_i = sum_j m_j W_ij [kg/m^3] at the predicted positions of all particles: walls and
    dummies advanced by dt u*_w like the fluid, the same u*_w = U^n + dt g that gives the
    Neumann data. With the walls left in place the fluid would look compressed against the bed
    by g dt^2 (2.9 % in the bottom row of still water at dx = 0.025 m), a bias the density term
    then acts on."""
    name = "density"
    writes = ("rho_star",)
    likely_cause = "non-finite predicted positions or a particle with no volume"

    def run(self, step):
        """rho* at the predicted positions, walls and dummies advanced by dt (u*_w - U)."""
        particles, state, arrays = step.particles, step.state, step.arrays
        x_density = particles.x.copy()
        solid = ~state.fluid
        x_density[solid] += step.dt * (arrays["ustar"][solid] - arrays["wall_vel"][solid])
        density_at(step, x_density)


def density_at(step, x_density):
    """Summation density of the step's particles at ``x_density`` into the state's rho*."""
    particles, state, stepper = step.particles, step.state, step.stepper
    summation_density(x_density, particles.vol, step.scene.rho0, state.nbr[0], state.nbr[1],
                      stepper.h, stepper.kernel, state.rho_star)


class FreeSurface(Stage):
    """The scene's free-surface detector (free_surface.STRATEGIES) at r*; only in the list when
    the detector re-detects (the fixed one keeps the case's flags)."""
    name = "free_surface"
    needs = ("rho_star",)
    writes = ("free_surface",)
    likely_cause = "a non-finite density or position"

    @classmethod
    def applies(cls, scene, stepper):
        """When the scene's detector re-detects every step."""
        return stepper.detector.changes

    def run(self, step):
        """Flags the fluid's free surface with the scene's detector."""
        detect(step)


def detect(step):
    """Runs the scene's detector on the step's particles (their free_surface flags)."""
    particles, state, stepper = step.particles, step.state, step.stepper
    particles.free_surface[:] = stepper.detector(particles, state.nbr, state.rho_star,
                                                 step.scene.rho0, stepper.h,
                                                 step.scene.numerics.kernel)
