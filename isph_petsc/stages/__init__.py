"""The projection step (isph_r_method.md 1, 5) as an ordered list of stage objects.

``STAGES`` is the order of a step; a scene's list is the stages whose ``applies`` says the
scene needs them (stepper.Stepper builds it once). The order is also the priority of the
failure check: the first stage in the list (over all ranks) that left a non-finite value is
the one the error message names. A new stage is a ``Stage`` subclass (stages/base.py) put at
its place in ``STAGES``; docs/extending.md has a worked example.
"""
from .base import PARTICLE_FIELDS, Stage, StageTimer, Step, check_names
from .checks import DomainCheck, Probes, RemoveLost
from .corrections import Shift, WallGuard
from .fields import Density, FreeSurface, Neighbours
from .motion import MoveWalls, Predict, Redistribute, Viscosity
from .projection import Continuity, Correct, PressureSolve, PressureSource, ProjectionCheck

STAGES = (Viscosity, Predict, MoveWalls, Redistribute, Neighbours, Density, FreeSurface,
          PressureSource, PressureSolve, Correct, ProjectionCheck, Continuity, WallGuard, Shift,
          DomainCheck, Probes, RemoveLost)


def stages_for(scene, stepper):
    """The stage objects ``scene`` needs, in step order (the same on every rank); their field
    names checked (check_names)."""
    stages = [cls() for cls in STAGES if cls.applies(scene, stepper)]
    check_names(stages)
    return stages


def failure_causes(stages):
    """{failure name: likely cause} of ``stages`` in priority order (the step order; a stage's
    own name first, then its further failures)."""
    out = {}
    for stage in stages:
        out[stage.name] = stage.likely_cause
        out.update(stage.failures)
    return out


__all__ = ["PARTICLE_FIELDS", "STAGES", "Stage", "StageTimer", "Step", "check_names", "failure_causes", "stages_for"]
