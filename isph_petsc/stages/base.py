"""What a stage is, and the data one step hands from stage to stage.

A stage is one named piece of the projection step. It declares, as class attributes:

  name          what it is timed and reported under (``/meta`` stages, ``stage_times_s``)
  applies       classmethod(scene, stepper) -> bool: whether the scene needs it at all (a stage
                a scene does not need is not in its list, not skipped at run time)
  needs         the per-particle fields whose ghost copies it reads: the stepper refreshes
                those of them that an earlier stage changed, just before it runs
  writes        the per-particle fields it changes: marked stale on the ghosts, and checked
                for non-finite values after it ran (wall and dummy entries are finite by
                construction, so a NaN or Inf found is the fluid's)
  likely_cause  what a non-finite value after it usually means, and what to try: the failure
                message names the first stage (in list order, over all ranks) that left one
  failures      further failure names it may report, with their causes (e.g. predict's
                "runaway")
  makes         the step arrays it creates (Step.arrays) for later stages to read
  counts        the per-step counts of owned particles it makes (Step.count): every row of
                /steps has them (0 before the stage ran), summed over the ranks

and implements ``run(step)`` (True ends the step early, on every rank together) and, when it
has any, ``diagnostics(step) -> dict``: per-step figures (counts of corrections made, a change
of energy) that go into the step's row of /steps.

Field names: x, u, p, free_surface, rho (the particle set), rho_star (the stepper's state),
x_n, u_n and acc (the step's start: positions, velocities, body acceleration), and the arrays
the stages make (``makes``: ustar, wall_vel, near, ustar_src, ...). The stepper checks every
name a stage needs or writes when it builds the list (check_names).
"""
import time
from collections import OrderedDict

import numpy as np

PARTICLE_FIELDS = ("x", "u", "p", "free_surface", "rho")
STEP_START = ("x_n", "u_n", "acc")      # the arrays every step starts with (Stepper.advance)


class Stage:
    """One named piece of the step (see the module docstring for what a stage declares)."""
    name = ""
    needs = ()
    writes = ()
    likely_cause = ""
    failures = {}
    makes = ()
    counts = ()
    timed_by_itself = False        # a stage that books its own sub-stage timings

    @classmethod
    def applies(cls, scene, stepper):
        """Whether ``scene`` needs this stage (the same answer on every rank)."""
        return True

    @classmethod
    def timing_names(cls):
        """The names its time is booked under (a stage with sub-stages lists them)."""
        return (cls.name,)

    def run(self, step):
        """Does the stage's work on ``step``; True ends the step here (collective)."""
        raise NotImplementedError

    def diagnostics(self, step):
        """Per-step figures of this stage for /steps (default none)."""
        return {}


def check_names(stages):
    """Raises ValueError naming a stage whose ``needs`` or ``writes`` names a field that no
    particle set, state or earlier stage provides (a misspelt name would otherwise never be
    refreshed, and show only on several ranks), or whose counts another stage also makes."""
    known = set(PARTICLE_FIELDS) | {"rho_star"} | set(STEP_START)
    counted = set()
    for stage in stages:
        known |= set(stage.makes)
        unknown = [n for n in tuple(stage.needs) + tuple(stage.writes) if n not in known]
        if unknown:
            raise ValueError(f"stage {stage.name!r} names the field(s) {', '.join(unknown)}, "
                             f"which no earlier stage makes; known: {', '.join(sorted(known))}")
        twice = counted & set(stage.counts)
        if twice:
            raise ValueError(f"stage {stage.name!r} counts {', '.join(sorted(twice))}, which an "
                             "earlier stage counts too")
        counted |= set(stage.counts)


class Step:
    """One step's data, handed from stage to stage: the stepper (its scene, state, decomposition,
    solver and timer), the step's dt [s], number and start time [s], its work arrays and its
    /steps entries ``info``."""

    def __init__(self, stepper, dt, number, time_now, where=""):
        self.stepper = stepper
        self.scene = stepper.scene
        self.state = stepper.state
        self.decomp = stepper.decomp
        self.dt = dt
        self.number = number
        self.time = time_now
        self.where = where            # "at step N, t = T s, " for the solver's messages
        self.frame_acc = None         # a frame's body force [m/s^2] this step (tank frame)
        self.arrays = {}
        self.info = {}
        # this rank's counts of owned particles, summed at the end: every stage's declared
        # counts, in stage order (the same keys, in the same order, on every rank)
        self.counts = {name: 0 for stage in stepper.stage_objects for name in stage.counts}
        self.refreshed = set()        # fields a stage refreshed on the ghosts while it ran
        self.checked = set()          # fields a stage already checked finite while it ran

    def count(self, name, value):
        """Adds a count of this rank's owned particles (summed over the ranks for /steps); the
        name must be in a stage's ``counts``."""
        if name not in self.counts:
            raise KeyError(f"count {name!r} is not declared in any stage's counts")
        self.counts[name] += int(value)

    @property
    def particles(self):
        """The current local particle set (owned first, then ghosts)."""
        return self.state.particles

    def field(self, name):
        """The per-particle array called ``name`` (see the module docstring)."""
        if name in PARTICLE_FIELDS:
            return getattr(self.state.particles, name)
        if name == "rho_star":
            return self.state.rho_star
        return self.arrays[name]

    def timed(self, name, t0):
        """Books the time since ``t0`` under ``name``; returns the time now."""
        t1 = time.perf_counter()
        self.stepper.timer.add(name, t1 - t0)
        return t1

    def halo(self, *names):
        """Refreshes the ghost copies of the named fields now (collective)."""
        self.stepper.refresh(names, self)

    def check(self, stage_name, names):
        """Remembers ``stage_name`` as the step's failure if it is the first to leave a
        non-finite value in the named float fields (a field checked once in the stage is not
        checked again; flags and counts cannot be non-finite)."""
        state = self.state
        names = [n for n in names if n not in self.checked
                 and self.field(n).dtype.kind == "f"]
        self.checked.update(names)
        if state.bad_stage is None and not all(np.isfinite(self.field(n)).all() for n in names):
            state.bad_stage = stage_name


class StageTimer:
    """Wall-clock seconds booked per stage name over the run."""

    def __init__(self):
        self.totals = OrderedDict()

    def add(self, name, seconds):
        """Books ``seconds`` under ``name``."""
        self.totals[name] = self.totals.get(name, 0.0) + seconds

    def as_dict(self):
        """{name: seconds} rounded to the microsecond."""
        return {k: round(v, 6) for k, v in self.totals.items()}
