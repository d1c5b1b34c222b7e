"""The run: builds the scene, sets up the decomposition, the solver and the stepper, and owns
the time loop, the output schedule and the progress lines (step, t, dt, solver iterations,
ETA; at most every 2 s). Time-step control is in time_control, restart in checkpoint, the
record and the summary in run_summary."""
import dataclasses
import math
import os
import sys
import time

import numpy as np

from . import __version__
from . import checkpoint as ckpt
from .config import ConfigError
from .energy import energy_scale
from .output import RunWriter, write_summary
from .parallel import Decomposition
from .paths import WriteError
from .petsc_setup import unused_options, user_options
from .pressure_system import Numerics
from .pressure import SolveStats
from .provenance import provenance
from .run_summary import CORRECTION_COUNTERS, RunRecord, build_summary, system_counters
from .stages import StageTimer
from .stepper import Stepper
from .time_control import TimeControl, fluid_speed_max


def spatial_order(x, cell):
    """Particle order by cell rows (y-major, then x): neighbours get nearby row ids, which keeps
    ILU(0) effective (GMRES+ILU at Ny=50: 78 iterations in builder order, 26 sorted) and the
    memory access local."""
    iy = np.floor((x[:, 1] - x[:, 1].min()) / cell).astype(np.int64)
    return np.lexsort((x[:, 0], iy))


def numerics_from(params):
    """The pressure_system.Numerics of a resolved configuration's parameters (a choice left
    None takes Numerics()'s default)."""
    pick = {k: params.get(k) for k in ("kernel", "h_factor", "r_factor", "n_theta", "mls",
                                       "equilibrate", "centre", "waterline_dirichlet",
                                       "row_bias", "sheet_rows")}
    if params.get("surface_mls") is not None:
        pick["surface_linear"] = params["surface_mls"] == "linear"
    return dataclasses.replace(Numerics(), **{k: v for k, v in pick.items() if v is not None})


def build_scene(case, config):
    """The scene of ``case`` for the resolved ``config`` (config.resolve), with the time step
    the run asks for (--dt, or --courant given: adaptive steps, unless a fixed step is also
    given), --snapshot-every and the particles in spatial order; the case's warnings printed
    once (rank 0)."""
    params, given = config.params, config.given
    try:
        scene = case.build(params, numerics_from(params))
    except ValueError as e:
        if isinstance(e, ConfigError):
            raise
        raise ConfigError(str(e)) from None
    run = {}
    if params.get("dt") is not None:
        run["fixed_dt"] = params["dt"]
    elif "courant" in given and params.get("dt_star") is None:
        run["fixed_dt"] = None          # an explicit Courant number asks for adaptive steps
    if params.get("snapshot_every") is not None:
        run["snapshot_every"] = params["snapshot_every"]
    particles = scene.particles
    run["particles"] = particles.take(spatial_order(particles.x, scene.dx))
    scene = dataclasses.replace(scene, **run)
    # the case's warnings (a length filled with the nearest whole number of spacings): said
    # once, by rank 0 (every rank builds the scene; without petsc4py loaded, as from a test,
    # there is one process), and kept with the case's facts (scene.info, written to /meta)
    if scene.warnings:
        scene.info["geometry_warnings"] = list(scene.warnings)
        petsc = sys.modules.get("petsc4py.PETSc")
        if petsc is None or petsc.COMM_WORLD.getRank() == 0:
            for warning in scene.warnings:
                print(warning, file=sys.stderr, flush=True)
    return scene


class Progress:
    """Progress lines on stdout at most every ``every`` seconds (or when forced); silent when
    quiet."""

    def __init__(self, quiet, stream=sys.stdout, every=2.0):
        self.quiet = quiet
        self.stream = stream
        self.every = every
        self.last = -1e9

    def __call__(self, msg, force=False):
        """Prints ``msg`` if the last line is older than ``every`` s, or if forced."""
        if self.quiet:
            return
        now = time.perf_counter()
        if force or now - self.last > self.every:
            print(msg, file=self.stream, flush=True)
            self.last = now


def _fmt_eta(seconds):
    """A wall-clock duration as 1m05s / 42s (? when unknown)."""
    if not np.isfinite(seconds):
        return "?"
    minutes, rest = divmod(int(round(seconds)), 60)
    return f"{minutes}m{rest:02d}s" if minutes else f"{rest}s"



def run(case, config, output, summary_path=None, quiet=False, comm=None, restart=None,
        checkpoint_interval=None, retry_half_dt=0):
    """Runs ``case`` with the resolved ``config`` (config.resolve); writes HDF5 to ``output``
    and the summary JSON; returns the summary dict. Raises ConfigError for bad input,
    PressureSolveError if a solve fails and
    SimulationError on a blow-up (the partial output is then kept as FILE.partial with status
    'failed'). Checkpoints go to FILE.checkpoint.h5 every ``checkpoint_interval`` seconds of
    simulated time (default t_end / 10; 0: none) and at the end; ``restart``: a checkpoint
    to continue from (any number of ranks; the output then holds the histories from t = 0
    and the snapshots from the restart on). ``retry_half_dt``: a step that blows up or whose
    pressure solve fails is taken again with half the time step, up to this many times (one
    rank only)."""
    from petsc4py import PETSc
    the_run = Run(case, config, output, comm or PETSc.COMM_WORLD, quiet, restart,
                  checkpoint_interval, retry_half_dt)
    return the_run.execute(summary_path)


# dt u_max / dx above which a step is not resolved: a particle can then cross more than its
# spacing, and the wall guard's band of dx/2, in one step
COURANT_RESOLVED = 1.0


class Run:
    """One run, set up (scene, decomposition, solver, stepper, output file) and then executed:
    the initial solve or the restart, the time loop, the summary."""

    def __init__(self, case, config, output, comm, quiet, restart, checkpoint_interval,
                 retry_half_dt):
        from .pressure import PressureSolver
        self.case, self.output, self.comm = case, output, comm
        self.params = config.as_dict()
        self.wall0 = time.perf_counter()
        self.timer = StageTimer()
        self.root = comm.getRank() == 0
        if retry_half_dt and comm.getSize() > 1:
            raise ConfigError(f"--retry-half-dt {retry_half_dt}: works on one rank only for now "
                              "(a distributed step moves particles between ranks); run without "
                              "it or on one rank")
        self.progress = Progress(quiet or not self.root)
        t = time.perf_counter()
        scene = self.scene = build_scene(case, config)      # every rank builds the same scene
        built = scene.particles
        x_start = built.x.copy()                 # where moving wall groups start (law X = 0)
        self.resume = None
        if restart is not None:
            self.resume = ckpt.ResumePoint(restart, case.NAME, self.params, scene, x_start)
            built, x_start = self.resume.particles, self.resume.x_start
        self.counts = {"n_fluid": built.n_fluid, "n_wall": built.n_wall,
                       "n_dummy": built.n_dummy}
        # ... and keeps its slab (ghost layer: the widest stencil, the pressure rows' R_i + 2h)
        self.decomp = Decomposition(comm if comm.getSize() > 1 else None,
                                    width=scene.numerics.stencil_radius(scene.dx) * (1.0 + 1e-9))
        carry = {"x_start": x_start}
        if self.resume is not None:
            carry["x_lists"] = self.resume.x_lists
        local, self.carry = self.decomp.distribute(built, carry)
        self.timer.add("build", time.perf_counter() - t)
        self.log = (lambda m: print(m, file=sys.stderr)) if self.root else (lambda m: None)
        self.solver = PressureSolver(comm, log=self.log)
        self.stepper = Stepper(scene, self.solver, self.timer, decomp=self.decomp,
                               particles=local, x_wall0=self.carry["x_start"])
        self.record = RunRecord(probe_names=tuple(scene.probes))
        self.time_control = TimeControl(scene, self.stepper, self.decomp, retry_half_dt,
                                        self.log, self.record.retried)
        self.checkpoint_interval = (scene.t_end / 10.0 if checkpoint_interval is None
                                    else checkpoint_interval)
        self.checkpoint_file = ckpt.checkpoint_path(output)
        self.meta = self._meta()
        self.options_checked = False

    def _meta(self):
        """The output's /meta entries (rank 0's provenance for all: git and /proc read once)."""
        scene, comm, solver = self.scene, self.comm, self.solver
        petsc_options = " ".join(f"-{k} {v}".strip() for k, v in user_options().items())
        provenance_info = self.decomp.bcast(
            provenance(ranks=comm.getSize(), petsc_options=petsc_options) if self.root else None)
        meta = {"case": self.case.NAME, "version": __version__, "provenance": provenance_info,
                "parameters": self.params, "numerics": dataclasses.asdict(scene.numerics),
                "petsc_options": petsc_options, "ranks": comm.getSize(), **self.counts,
                "dx": scene.dx, "rho0": scene.rho0, "gravity": list(scene.gravity),
                "ksp_type": solver.ksp_type, "pc_type": solver.pc_type,
                "time_scale": scene.time_scale, "t_end": scene.t_end,
                "stages": self.stepper.stages, "free_surface_detector": scene.free_surface,
                "info": scene.info}
        meta["energy_scale"], meta["energy_scale_from"] = energy_scale(scene)
        if self.resume is not None:
            meta.update(self.resume.meta())
        return meta

    def check_options(self):
        """Every PETSc option given must have been read by the first pressure solve (PC set-up
        included); one that was not is a typo or does not fit the chosen method."""
        unused = [option for option in unused_options()
                  if not option.startswith("-isph_fallback_")]
        if unused:
            raise ConfigError(
                f"PETSc option(s) {' '.join(unused)} given but not read by any PETSc object in "
                f"the first pressure solve (ksp {self.solver.ksp_type}, pc "
                f"{self.solver.pc_type}): misspelt, or not an option of this method or "
                "preconditioner. Check the spelling (-help lists PETSc's options); the run was "
                "stopped there.")

    def record_solve(self, step, t_now, stats):
        """A pressure solve and the probes after it, into the record and the output."""
        if not self.options_checked:        # this process's first solve (a restart's too)
            self.check_options()
            self.options_checked = True
        self.record.add_solve(step, t_now, stats, self.stepper.probe_values)
        self.writer.append_solve(step, t_now, stats)
        self.writer.append_probes(t_now, self.stepper.probe_values)

    def execute(self, summary_path):
        """Runs to t_end and returns the summary (written to ``summary_path`` if given)."""
        if summary_path and self.root and os.path.exists(summary_path):
            os.remove(summary_path)
        self.writer = RunWriter(self.output, self.meta, probe_names=tuple(self.scene.probes),
                                decomp=self.decomp)
        try:
            self.time_loop()
        except BaseException as e:
            if isinstance(e, WriteError):     # raised on every rank together: name what is kept
                e.checkpoint, e.partial = self.writer.checkpoint, self.writer.partial
            self.writer.close(f"failed: {e}")
            raise
        return self.finish(summary_path)

    def start(self):
        """The initial pressure solve (or the restart's state); returns (t, step, next
        snapshot time)."""
        stepper = self.stepper
        if self.resume is None:
            stats = stepper.initial_solve()
            t = time.perf_counter()
            self.record.initial_counters.update(
                system_counters(stepper.last_system, self.decomp),
                krylov_failures=int(not stats.krylov_converged),
                direct_fallbacks=int(stats.direct_fallback))
            self.record_solve(0, 0.0, stats)
            self.writer.write_snapshot(0, 0.0, stepper.particles,
                                       extra={"row_type": stepper.last_system.row_type,
                                              "density": stepper.snapshot_density()})
            self.writer.flush()
            self.timer.add("output", time.perf_counter() - t)
            self.progress(f"step 0  t = 0 s  initial pressure solve: {stats.iterations} "
                          f"iterations ({stats.reason_name}), true residual "
                          f"{stats.true_residual_norm:.2e}", force=True)
            return 0.0, 0, self.snapshot_every
        # the interrupted run's state and histories, then on as it would have gone
        stepper.resume(self.carry["x_lists"])
        self.resume.replay_into(self.record, self.writer, SolveStats)
        self.progress(f"restarted from {self.resume.path} at step {self.resume.step}, t = "
                      f"{self.resume.time:.6g} s", force=True)
        return self.resume.time, self.resume.step, self.resume.next_snapshot(
            self.snapshot_every)

    def save_checkpoint(self, t_now, step, next_snapshot):
        """The checkpoint of the state after step ``step`` (collective)."""
        t = time.perf_counter()
        ckpt.save_run(self.checkpoint_file, self, t_now, step, next_snapshot)
        self.writer.checkpoint = (self.checkpoint_file, t_now)   # named when a write fails
        self.timer.add("checkpoint", time.perf_counter() - t)

    def time_loop(self):
        """From the start (or restart) to t_end: steps, rows, snapshots, checkpoints,
        progress."""
        scene, stepper, comm = self.scene, self.stepper, self.comm
        self.progress(f"{self.case.NAME}: {self.counts['n_fluid']} fluid, "
                      f"{self.counts['n_wall']} wall, {self.counts['n_dummy']} dummy particles, "
                      f"dx = {scene.dx:g} m; ksp {self.solver.ksp_type}, pc "
                      f"{self.solver.pc_type}; t_end {scene.t_end:g} s"
                      + (f"; {comm.getSize()} ranks" if comm.getSize() > 1 else ""), force=True)
        if scene.t_end > 0:
            self.progress("stages per step: " + " -> ".join(stepper.stages), force=True)
        self.snapshot_every = scene.snapshot_every or (scene.t_end / 40.0 if scene.t_end > 0
                                                       else 0.0)
        t_now, step, next_snapshot = self.start()
        interval = self.checkpoint_interval
        next_checkpoint = t_now + interval if interval > 0 else np.inf
        loop0 = time.perf_counter()
        end = scene.t_end * (1.0 - 1e-12)
        while t_now < end:
            stats, dt, limit, halvings = self.time_control.take_step(step, t_now)
            step += 1
            t_now += dt
            self.time_control.check_collapse(step, t_now, dt, limit)
            t = time.perf_counter()
            umax = self.step_row(step, t_now, dt, stats, halvings)
            snapshot_due = ((self.snapshot_every > 0
                             and t_now >= next_snapshot * (1.0 - 1e-9)) or t_now >= end)
            if snapshot_due:
                self.writer.write_snapshot(step, t_now, stepper.particles,
                                           extra={"row_type": stepper.last_system.row_type,
                                                  "density": stepper.snapshot_density()})
                while next_snapshot <= t_now * (1.0 + 1e-9):
                    next_snapshot += self.snapshot_every if self.snapshot_every > 0 else np.inf
            self.writer.flush(force=snapshot_due)
            self.timer.add("output", time.perf_counter() - t)
            if t_now >= next_checkpoint * (1.0 - 1e-9) and t_now < end:
                self.save_checkpoint(t_now, step, next_snapshot)
                while next_checkpoint <= t_now * (1.0 + 1e-9):
                    next_checkpoint += interval
            elapsed = time.perf_counter() - loop0
            eta = elapsed / t_now * (scene.t_end - t_now) if t_now > 0 else np.inf
            self.progress(f"step {step}  t = {t_now:.4g} s ({t_now / scene.time_scale:.3f} t*)  "
                          f"dt = {dt:.3g} s ({limit})  ksp {stats.iterations} it  u_max "
                          f"{umax:.3g} m/s  ETA {_fmt_eta(eta)}", force=t_now >= end)
        if interval > 0 and step > 0:
            # the end state: a later run goes on from it
            self.save_checkpoint(t_now, step, next_snapshot)

    def step_row(self, step, t_now, dt, stats, halvings):
        """The step's row of /steps (every counter in every row, 0 where its stage did not
        run) and its solve into the record; warns about lost particles. Returns u_max [m/s]."""
        stepper, record, decomp = self.stepper, self.record, self.decomp
        particles, fluid = stepper.particles, stepper.fluid
        n_lost = stepper.step_info.get("lost_particles", 0)
        if n_lost:
            if self.root and (record.lost == 0 or step - record.last_lost_warning >= 200):
                print(f"warning: step {step}: {n_lost} fluid particle(s) left the domain "
                      f"{tuple(round(v, 4) for v in self.scene.domain)} and were removed "
                      f"({record.lost + n_lost} so far; the volume probe shows the loss)",
                      file=sys.stderr)
                record.last_lost_warning = step
            record.lost += n_lost
        umax = fluid_speed_max(particles, fluid, decomp)
        owned = particles.n_owned
        n_surface = int(np.count_nonzero(particles.free_surface[:owned] & fluid[:owned]))
        # the fluid's pressure range at every step (a criterion such as "never below -1 atm"
        # needs every step, not the snapshots)
        p_fluid = particles.p[:owned][fluid[:owned]]
        p_min = float(decomp.allmin(float(p_fluid.min()) if p_fluid.size else math.inf))
        p_max = float(decomp.allmax(float(p_fluid.max()) if p_fluid.size else -math.inf))
        row = {"step": step, "time": t_now, "dt": dt, "u_max": umax,
               "p_min": p_min, "p_max": p_max,
               "n_free_surface": int(decomp.allsum(n_surface)),
               **{k: 0 for k in CORRECTION_COUNTERS},
               **system_counters(stepper.last_system, decomp), **stepper.step_info,
               "lost_particles": n_lost, "lost_particles_so_far": record.lost,
               "krylov_failures": int(not stats.krylov_converged),
               "direct_fallbacks": int(stats.direct_fallback), "retries": halvings}
        record.step_rows.append(row)
        self.record_solve(step, t_now, stats)
        self.writer.append_step(row)
        return umax

    def warn_courant(self, stepping):
        """One line on stderr (rank 0, at the end of the run) if dt u_max / dx passed 1 at some
        step: the fastest particle could cross more than its spacing in one step, which the
        neighbour lists and the wall guard's band of dx/2 assume it does not (at 40x80 the dam
        break's dissipation depends on dt from there: docs/design_findings.md, tenth and
        thirteenth passes)."""
        if not self.root or not stepping or not stepping["courant_max"] > COURANT_RESOLVED:
            return
        how = ("a smaller --dt (or --dt-star)" if stepping["fixed_dt"] is not None
               else "a smaller --courant")
        print(f"warning: dt u_max / dx reached {stepping['courant_max']:.3g} (t = "
              f"{stepping['courant_max_time']:.4g} s): the fastest fluid particle could cross "
              "more than its spacing in one step, which the step does not resolve (in the dam "
              "break the energy lost then depends on dt). Use "
              f"{how} for results that do not depend on it (summary: "
              "time_stepping.courant_max).", file=sys.stderr)

    def finish(self, summary_path):
        """The case's metrics on the whole flow (rank 0, particles gathered by gid), the
        summary, the output sealed; returns the summary."""
        scene, decomp = self.scene, self.decomp
        history = {k: np.asarray(v) for k, v in self.record.history.items()}
        whole = decomp.gather_particles(self.stepper.particles)
        metrics = scene.metrics(whole, history) if scene.metrics and self.root else {}
        metrics = decomp.bcast(metrics)
        summary = build_summary(self, metrics)
        summary["wall_time_s"] = round(time.perf_counter() - self.wall0, 6)
        self.warn_courant(summary.get("time_stepping"))
        self.writer.close("complete", {"stage_times_s": summary["stage_times_s"],
                                       "wall_time_s": summary["wall_time_s"],
                                       "metrics": metrics})
        if summary_path:
            write_summary(summary_path, summary, decomp, self.writer.checkpoint, self.output)
        return summary
