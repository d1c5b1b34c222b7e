"""The stages that keep the corrected particle set usable: the wall guard and particle
shifting."""
import numpy as np

from ..kernels.gradients import MIN_CORRECTION_DET
from ..kernels.shifting import shifting_displacement, velocity_change_of_shift, wall_guard
from .base import Stage


class WallGuard(Stage):
    """Keeps fluid particles at least dx/2 off the wall line (their normal velocity towards the
    wall removed); counts the particles it moved. Only for scenes with walls."""
    name = "wall_guard"
    writes = ("u", "x")
    likely_cause = "a particle pushed back from a wall with a non-finite velocity"

    @classmethod
    def applies(cls, scene, stepper):
        return stepper.has_walls

    def run(self, step):
        ps, st = step.particles, step.state
        moved = wall_guard(ps.x, ps.u, ps.kind, ps.normal, step.arrays["wall_vel"], st.nbr[0],
                           st.nbr[1], 0.5 * step.scene.dx, ps.n_owned)
        step.count("wall_guard_moves", moved)


class Shift(Stage):
    """Lind et al. (2012) particle shifting with the free-surface correction, the displacement
    capped at 0.2 dx, and the velocity carried with the shift, u += (dr . grad) u, limited to
    the neighbours' range. Only when --shifting A > 0."""
    name = "shift"
    needs = ("x", "u", "free_surface")
    writes = ("u", "x")
    likely_cause = "the shifting displacement of a particle with a degenerate neighbourhood"

    @classmethod
    def applies(cls, scene, stepper):
        return scene.shifting > 0.0

    def run(self, step):
        ps, st, stepper, scene = step.particles, step.state, step.stepper, step.scene
        fluid = st.fluid
        shift = np.zeros((len(ps), 2))
        speed = np.sqrt((ps.u ** 2).sum(axis=1))
        step.count("shift_capped", shifting_displacement(
            ps.x, ps.vol, ps.kind, speed, ps.free_surface, st.nbr[0], st.nbr[1], stepper.h,
            stepper.kernel, scene.shifting, step.dt, scene.dx, 0.2 * scene.dx, shift,
            ps.n_owned))
        du = np.zeros((len(ps), 2))
        step.count("shift_velocity_limited", velocity_change_of_shift(
            ps.x, ps.vol, ps.u, shift, fluid, ps.kind, st.nbr[0], st.nbr[1], stepper.h,
            stepper.kernel, MIN_CORRECTION_DET, du, ps.n_owned))
        ps.u[fluid] += du[fluid]
        ps.x[fluid] += shift[fluid]
