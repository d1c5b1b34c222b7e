"""Probes a case attaches to its scene: each is a callable f(context) -> float evaluated after
every pressure solve and stored as /probes/<name> (context: stages.checks.ProbeContext). Probes
are collective: each rank uses its owned particles and context.decomp reduces over the ranks,
so all ranks return the value a serial run computes (to round-off: sums are taken in another
order)."""
import numpy as np

from .kernels.probes import shepard_sums, surface_height
from .particles import FLUID


class WallPressure:
    """Pressure at a sensor point, kernel-averaged over the fluid particles within 2h (as a
    sensor averages over its face); 0 when no fluid is near (a dry sensor)."""

    def __init__(self, x, y):
        """The sensor at (x, y) [m]."""
        self.x, self.y = float(x), float(y)

    @staticmethod
    def average_at(context, x, y):
        """The kernel average of the fluid pressure [Pa] at (x, y) [m] (0 where no fluid is
        within 2h). Collective."""
        particles = context.particles
        numerator, denominator = shepard_sums(x, y, particles.x, particles.vol, particles.p,
                                              (particles.kind == FLUID) & context.owned,
                                              context.h, context.kernel)
        numerator = context.decomp.allsum(numerator)
        denominator = context.decomp.allsum(denominator)
        return numerator / denominator if denominator > 0.0 else 0.0

    def __call__(self, context):
        return self.average_at(context, self.x, self.y)


class MovingWallPressure(WallPressure):
    """A sensor fixed to a moving wall group: WallPressure at (x, y) + X(t) of its motion law."""

    def __init__(self, x, y, law):
        super().__init__(x, y)
        self.law = law

    def __call__(self, context):
        X = self.law.state(context.time)[0]
        return self.average_at(context, self.x + X[0], self.y + X[1])


class SurgeFront:
    """Distance from the wall at x_wall to the leading particle of the flow's main body (the
    largest set of fluid particles linked closer than 1.5 dx: spray and droplets excluded)."""

    def __init__(self, x_wall, direction=1.0):
        """The wall at x = x_wall [m]; direction +1 for a flow towards +x, -1 towards -x."""
        self.x_wall, self.direction = float(x_wall), float(direction)

    def __call__(self, context):
        x_body = context.particles.x[context.body & context.owned, 0]
        lead = (float(np.max(self.direction * (x_body - self.x_wall))) if x_body.size
                else -np.inf)
        return float(context.decomp.allmax(lead))


class ColumnHeight:
    """Height above the bed y_bed of the main body's highest particle within 1.5 dx of the wall
    line x = x_wall (the residual column of a dam break)."""

    def __init__(self, x_wall, y_bed):
        """The wall line x = x_wall [m] and the bed's height y_bed [m]."""
        self.x_wall, self.y_bed = float(x_wall), float(y_bed)

    def __call__(self, context):
        particles = context.particles
        near = (context.body & context.owned
                & (np.abs(particles.x[:, 0] - self.x_wall) < 1.5 * context.dx))
        top = float(context.decomp.allmax(float(particles.x[near, 1].max()) if near.any()
                                          else -np.inf))
        return top - self.y_bed if np.isfinite(top) else 0.0


class WaveGauge:
    """Free-surface elevation eta = y_s - y_still at the horizontal position x (+ X(t) of the
    motion law ``law`` when given: a gauge fixed to a moving tank, like MovingWallPressure).

    y_s is the highest y on the vertical line through the gauge at which the kernel-summed
    fluid fraction phi(y) = sum_j V_j W(|(x, y) - x_j|, h) of the main body (context.body: spray
    and droplets do not count) falls through 1/2 (kernels.probes.surface_height, scanned in
    steps of dx/4 and bisected to 1e-6 dx). phi is ~1 inside the fluid; by the kernel's
    symmetry a fluid half-space gives exactly 1/2 on its face, so y_s is the top of the
    particles' dx-by-dx cells (the top row + dx/2 on a lattice at rest), smoothed over 2h
    along x rather than taken from a single particle. NaN where the line is dry. Only fluid
    counts, so a gauge closer than ~2h to a wall, whose support is then cut by the wall, reads
    low (sloshing gauge 0.05 m from the wall, still water: -0.002 dx at dx = 0.023 m, -0.17 dx
    at dx = 0.05 m)."""

    def __init__(self, x, y_still, law=None):
        """The gauge at x [m] on still water of surface height y_still [m]."""
        self.x, self.y_still, self.law = float(x), float(y_still), law

    def __call__(self, context):
        x = self.x + (self.law.state(context.time)[0][0] if self.law is not None else 0.0)
        particles = context.particles
        use = context.body & context.owned
        if context.decomp.size > 1:
            # the main body's particles within 2h of the line, from every rank (a few columns)
            near = np.flatnonzero(use & (np.abs(particles.x[:, 0] - x) < 2.0 * context.h))
            rows = context.decomp.allgather_rows(np.column_stack([particles.x[near],
                                                                  particles.vol[near]]))
            positions = np.ascontiguousarray(rows[:, :2])
            vol = np.ascontiguousarray(rows[:, 2])
            use = np.ones(positions.shape[0], bool)
        else:
            positions, vol = particles.x, particles.vol
        y_surface = surface_height(x, positions, vol, use, context.h, context.kernel,
                                   0.25 * context.dx, 1e-6 * context.dx)
        return float(y_surface - self.y_still)


class FluidVolume:
    """Particle count times cell area dx^2 (what the particles represent)."""

    def __call__(self, context):
        n = int(np.count_nonzero(context.particles.kind[: context.particles.n_owned] == FLUID))
        return float(context.decomp.allsum(n) * context.dx ** 2)
