"""The stages at the end of a step: the check that no particle was thrown out of the domain,
the case's probes and the removal of fluid that left the domain."""
from ..kernels.neighbours import count_outside
from ..kernels.probes import fluid_components
from ..parallel import Decomposition, largest_component
from ..particles import FLUID
from .base import PARTICLE_FIELDS, Stage


class DomainCheck(Stage):
    """A fluid particle outside the domain widened by its own size at the end of the step has
    been thrown there by this step's correction or shift: the step is reported (and retried
    with --retry-half-dt), not the next one."""
    name = "domain_check"
    needs = ("x",)
    likely_cause = "a non-finite position"
    failures = {"thrown": "a pressure gradient or shift over a degenerate neighbourhood threw a "
                          "fluid particle outside the domain widened by its own size in this "
                          "step"}

    def run(self, step):
        """Fails the step ('thrown') if a fluid particle is outside the widened domain."""
        particles, state = step.particles, step.state
        if state.bad_stage is None and count_outside(particles.x, particles.kind, FLUID,
                                                     *step.stepper.runaway_box):
            state.bad_stage = "thrown"


class ProbeContext:
    """What probes may use at the end of a step: ``particles`` (owned first, then ghosts), the
    neighbour lists ``nbr``, h [m], the kernel id, dx [m], the time [s], the decomposition
    (reductions over ranks) and the main body of the flow ``body`` (computed once per step on
    first use; collective). ``owned`` masks this rank's particles:
    a probe sums or maximises over them and reduces over the ranks, so that every rank returns
    the same value."""

    def __init__(self, particles, nbr, h, kernel, dx, time=0.0, decomp=None):
        self.particles, self.nbr, self.h, self.kernel, self.dx = particles, nbr, h, kernel, dx
        self.time = time
        self.decomp = decomp or Decomposition(None, 0.0)
        self.owned = particles.owned_mask()
        self._body = None

    @property
    def body(self):
        """Mask of the particles in the largest connected body of fluid (collective)."""
        if self._body is None:
            particles = self.particles
            fluid = particles.kind == FLUID
            root = fluid_components(particles.x, fluid, self.nbr[0], self.nbr[1], 1.5 * self.dx)
            self._body = largest_component(self.decomp, root, particles.gid, fluid, self.owned)
        return self._body


class Probes(Stage):
    """The case's probes (scene.probes, /probes/<name>), sampled on the step's final state."""
    name = "probes"
    needs = PARTICLE_FIELDS
    likely_cause = "a probe of a non-finite field"

    @classmethod
    def applies(cls, scene, stepper):
        """When the case has probes."""
        return bool(scene.probes)

    def run(self, step):
        """Samples every probe at t + dt."""
        step.stepper.sample_probes(step.time + step.dt)


class RemoveLost(Stage):
    """Removes fluid particles that left the scene's domain (spray thrown over a wall); their
    number is the step's lost_particles (the volume probe shows the loss). Only for scenes
    with a domain."""
    name = "remove_lost"
    likely_cause = "a non-finite position"

    @classmethod
    def applies(cls, scene, stepper):
        """When the scene has a domain."""
        return scene.domain is not None

    def run(self, step):
        """Removes the fluid outside the domain; its count is lost_particles."""
        step.info["lost_particles"] = step.stepper.drop_fluid_outside(step.scene.domain)
