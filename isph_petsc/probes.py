"""Probes a case attaches to its scene: each is a callable f(ctx) -> float evaluated after every
pressure solve and stored as /probes/<name> (ctx: stepper.ProbeContext)."""
import numpy as np

from .kernels.probes import shepard_at
from .particles import FLUID


class WallPressure:
    """Pressure at a sensor point, kernel-averaged over the fluid particles within 2h (as a
    sensor averages over its face); 0 when no fluid is near (a dry sensor)."""

    def __init__(self, x, y):
        self.x, self.y = float(x), float(y)

    @staticmethod
    def average_at(ctx, x, y):
        ps = ctx.ps
        v = shepard_at(x, y, ps.x, ps.vol, ps.p, ps.kind == FLUID, ctx.h, ctx.kernel)
        return 0.0 if np.isnan(v) else v

    def __call__(self, ctx):
        return self.average_at(ctx, self.x, self.y)


class MovingWallPressure(WallPressure):
    """A sensor fixed to a moving wall group: WallPressure at (x, y) + X(t) of its motion law."""

    def __init__(self, x, y, law):
        super().__init__(x, y)
        self.law = law

    def __call__(self, ctx):
        X = self.law.state(ctx.time)[0]
        return self.average_at(ctx, self.x + X[0], self.y + X[1])


class SurgeFront:
    """Distance from the wall at x_wall to the leading particle of the flow's main body (the
    largest set of fluid particles linked closer than 1.5 dx: spray and droplets excluded)."""

    def __init__(self, x_wall, direction=1.0):
        self.x_wall, self.direction = float(x_wall), float(direction)

    def __call__(self, ctx):
        xb = ctx.ps.x[ctx.body, 0]
        return float(np.max(self.direction * (xb - self.x_wall)))


class ColumnHeight:
    """Height above the bed y_bed of the main body's highest particle within 1.5 dx of the wall
    line x = x_wall (the residual column of a dam break)."""

    def __init__(self, x_wall, y_bed):
        self.x_wall, self.y_bed = float(x_wall), float(y_bed)

    def __call__(self, ctx):
        ps = ctx.ps
        near = ctx.body & (np.abs(ps.x[:, 0] - self.x_wall) < 1.5 * ctx.dx)
        return float(ps.x[near, 1].max() - self.y_bed) if near.any() else 0.0


class FluidVolume:
    """Particle count times cell area dx^2 (what the particles represent)."""

    def __call__(self, ctx):
        return float(np.count_nonzero(ctx.ps.kind[: ctx.ps.n_owned] == FLUID) * ctx.dx ** 2)
