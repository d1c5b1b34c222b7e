"""The stages that move particles before the pressure solve: viscosity, predict, the walls'
motion and, on several ranks, the migration of particles to their new owners."""
import numpy as np

from ..kernels.gradients import viscous_acceleration
from ..kernels.neighbours import count_outside
from ..particles import DUMMY, FLUID
from .base import Stage


class Viscosity(Stage):
    """nu lap u^n in Morris form at r^n, added to the fluid's acceleration (the previous step's
    neighbour lists, built at r*_{n-1}, within a skin of R_i of r^n)."""
    name = "viscosity"
    needs = ("u",)
    makes = ("visc",)
    writes = ("visc",)
    likely_cause = "two particles (nearly) on top of each other, or --nu too large for dt"

    @classmethod
    def applies(cls, scene, stepper):
        """When nu > 0."""
        return scene.nu > 0.0

    def run(self, step):
        """Adds the viscous acceleration [m/s^2] to the fluid's."""
        particles, state = step.particles, step.state
        fluid = state.fluid
        visc = np.zeros((len(particles), 2))
        viscous_acceleration(particles.x, particles.vol, particles.u, fluid, state.nbr[0],
                             state.nbr[1], step.stepper.h, step.stepper.kernel, step.scene.nu,
                             visc)
        step.arrays["acc"][fluid] += visc[fluid]
        step.arrays["visc"] = visc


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
