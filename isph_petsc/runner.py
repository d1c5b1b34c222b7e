"""The run: builds the scene, owns the time loop, time-step control, output schedule, progress
(step, t, dt, solver iterations, ETA; at most every 2 s) and the summary."""
import dataclasses
import json
import os
import sys
import time

import numpy as np

from . import __version__
from . import checkpoint as ckpt
from .config import ConfigError
from .output import RunWriter, write_summary
from .parallel import Decomposition
from .paths import WriteError
from .petsc_setup import unused_options, user_options
from .pressure_system import Numerics
from .pressure import PressureSolveError, SolveStats
from .provenance import provenance
from .stepper import StageTimer, Stepper


def spatial_order(x, cell):
    """Particle order by cell rows (y-major, then x): neighbours get nearby row ids, which keeps
    ILU(0) effective (GMRES+ILU at Ny=50: 78 iterations in builder order, 26 sorted) and the
    memory access local."""
    iy = np.floor((x[:, 1] - x[:, 1].min()) / cell).astype(np.int64)
    return np.lexsort((x[:, 0], iy))


def numerics_from(params):
    """The Numerics of the command line's parameters; a choice left unset (None) takes
    Numerics()'s default here and may take the case's own in its build."""
    base = Numerics()
    pick = {k: params.get(k) for k in ("kernel", "h_factor", "r_factor", "n_theta", "mls",
                                       "equilibrate", "centre", "waterline_dirichlet")}
    if params.get("surface_mls") is not None:
        pick["surface_linear"] = params["surface_mls"] == "linear"
    return dataclasses.replace(base, **{k: v for k, v in pick.items() if v is not None})


# common parameters that, when given, replace the scene attribute of the same name
SCENE_OVERRIDES = ("shifting", "gradient", "free_slip", "clamp_negative_pressure", "free_surface",
                   "snapshot_every", "nu", "gamma")
DT_COLLAPSE = 1e-4    # an adaptive dt below this fraction of 0.25 sqrt(dx/g) means a runaway


# What the scheme corrects or works around, counted per time step in /steps (every key in every
# row, 0 where the stage does not run) and over the whole run in the summary's "corrections"
# (totals, per-step maxima and the number of steps with any). The README's "Run counters"
# section documents them; the summary's "corrections.initial_solve" holds the t = 0 solve's.
CORRECTION_COUNTERS = {
    "pinned_blocks": "connected blocks of the pressure system with no Dirichlet row (sealed "
                     "water, a lone droplet), made regular by pinning one particle to p = 0",
    "inner_to_interp": "inner fluid rows whose Rankine row lost its diagonal dominance, "
                       "replaced by a Shepard interpolation of the neighbours",
    "neumann_to_interp": "wall Neumann rows with a singular moment matrix, replaced by "
                         "interpolation rows",
    "mls_linear": "MLS evaluations (circle points and centres) done at linear order instead of "
                  "the chosen one (near the surface with --surface-mls linear, or a fallback)",
    "mls_shepard": "MLS evaluations at Shepard order (too few neighbours for linear, and every "
                   "interpolation row)",
    "mls_kernel": "MLS evaluations at plain kernel weights (a degenerate neighbourhood)",
    "mls_no_nodes": "MLS evaluations with no neighbour in the support",
    "uncorrected_gradients": "pressure gradients whose correction matrix was near singular, "
                             "taken uncorrected",
    "wall_guard_moves": "fluid particles pushed back to dx/2 off a wall line",
    "shift_capped": "shifting displacements capped at 0.2 dx",
    "shift_velocity_limited": "particles whose shifted velocity the Barth-Jespersen limit "
                              "clipped to the neighbours' range",
    "lost_particles": "fluid particles that left the domain and were removed",
    "krylov_failures": "pressure solves whose Krylov method did not converge",
    "direct_fallbacks": "pressure solves rescued by the direct LU after a Krylov failure",
    "retries": "times the step was taken again with half the time step (--retry-half-dt)",
}
# the pressure system's counters: name -> key of PressureSystem.mls_counts (None: .pinned)
SYSTEM_COUNTERS = {"pinned_blocks": None, "inner_to_interp": "inner_to_interp",
                   "neumann_to_interp": "neumann_to_interp", "mls_linear": "linear",
                   "mls_shepard": "shepard", "mls_kernel": "kernel", "mls_no_nodes": "no_nodes",
                   "mls_quadratic": "quadratic"}
MAX_LISTED_STEPS = 100       # steps listed by name in the summary (the counts cover them all)


def system_counters(system, decomp):
    """The pressure system's counters over all ranks (one reduction): pinned blocks (already
    global) and the MLS and row-kind counts (each rank's own rows)."""
    names = [k for k in SYSTEM_COUNTERS if SYSTEM_COUNTERS[k] is not None]
    local = np.array([system.mls_counts[SYSTEM_COUNTERS[k]] for k in names], np.int64)
    tot = decomp.allsum(local) if decomp.size > 1 else local
    out = {"pinned_blocks": int(system.pinned)}
    out.update({k: int(v) for k, v in zip(names, tot)})
    return out


def correction_summary(step_rows, initial):
    """The run's "corrections": for every counter its total over the steps, its largest
    per-step value and the number of steps with any; the t = 0 solve's counters apart."""
    keys = list(CORRECTION_COUNTERS) + ["mls_quadratic"]
    cols = {k: np.array([r.get(k, 0) for r in step_rows], np.int64) for k in keys}
    return {"total": {k: int(c.sum()) for k, c in cols.items()},
            "max_per_step": {k: int(c.max()) if c.size else 0 for k, c in cols.items()},
            "steps_with": {k: int(np.count_nonzero(c)) for k, c in cols.items()},
            "initial_solve": dict(initial)}


def listed_steps(steps):
    """The steps as a list for the summary: all of them up to MAX_LISTED_STEPS, else the first
    MAX_LISTED_STEPS (the count beside it covers all)."""
    return [int(s) for s in steps[:MAX_LISTED_STEPS]]


class SimulationError(RuntimeError):
    """The flow blew up (non-finite positions or velocities); the message says when."""


def build_scene(case, params):
    try:
        scene = case.build(params, numerics_from(params))
    except ValueError as e:
        if isinstance(e, ConfigError):
            raise
        raise ConfigError(str(e)) from None
    # run-control parameters common to every case override the case's choices
    if params.get("dt") is not None:
        scene.fixed_dt = params["dt"]
    if params.get("courant") is not None:
        scene.courant = params["courant"]
        if params.get("dt") is None and params.get("dt_star") is None:
            scene.fixed_dt = None         # an explicit Courant number asks for adaptive steps
    for name in SCENE_OVERRIDES:
        if params.get(name) is not None:
            setattr(scene, name, params[name])
    ps = scene.particles
    scene.particles = ps.take(spatial_order(ps.x, scene.dx))
    # the case's warnings (a length filled with the nearest whole number of spacings): said
    # once, by rank 0 (every rank builds the scene; without petsc4py loaded, as from a test,
    # there is one process), and kept with the case's facts (scene.info, written to /meta)
    if scene.warnings:
        scene.info["geometry_warnings"] = list(scene.warnings)
        petsc = sys.modules.get("petsc4py.PETSc")
        if petsc is None or petsc.COMM_WORLD.getRank() == 0:
            for w in scene.warnings:
                print(w, file=sys.stderr, flush=True)
    return scene


def gravity_dt(scene):
    """The gravity limit 0.25 sqrt(dx/|g|) of the time step (inf without gravity)."""
    g = float(np.hypot(*scene.gravity))
    return 0.25 * np.sqrt(scene.dx / g) if g > 0 else np.inf


def fluid_speed_max(ps, fluid, decomp=None):
    """Largest speed of the owned fluid particles over all ranks (0 without fluid)."""
    f = fluid[: ps.n_owned]
    v = float(np.sqrt((ps.u[: ps.n_owned][f] ** 2).sum(axis=1).max())) if f.any() else 0.0
    return float(decomp.allmax(v)) if decomp is not None else v


def time_step(scene, ps, fluid, decomp=None):
    """dt = min(courant dx/|u|max, 0.125 dx^2/nu, 0.25 sqrt(dx/|g|)) (isph_r_method.md 5), or
    the scene's fixed dt (the same on every rank)."""
    if scene.fixed_dt is not None:
        return scene.fixed_dt, "fixed"
    cands = {"gravity": gravity_dt(scene)}
    umax = fluid_speed_max(ps, fluid, decomp)
    if umax > 0:
        cands["cfl"] = scene.courant * scene.dx / umax
    if scene.nu > 0:
        cands["viscous"] = 0.125 * scene.dx ** 2 / scene.nu
    k = min(cands, key=cands.get)
    return cands[k], k


class Progress:
    def __init__(self, quiet, stream=sys.stdout, every=2.0):
        self.quiet = quiet
        self.stream = stream
        self.every = every
        self.last = -1e9

    def __call__(self, msg, force=False):
        if self.quiet:
            return
        now = time.perf_counter()
        if force or now - self.last > self.every:
            print(msg, file=self.stream, flush=True)
            self.last = now


def _fmt_eta(seconds):
    if not np.isfinite(seconds):
        return "?"
    m, s = divmod(int(round(seconds)), 60)
    return f"{m}m{s:02d}s" if m else f"{s}s"


# a close pair of particles (0.5 dx) can start a pressure oscillation that grows by a factor of
# about 3 per step, whatever dt is (still water with 30 % jitter: the same blow-up after 113-138
# steps at dt = 0.5-2.5 ms); shifting separates the pair and the run completes
SHIFTING_HINT = (" Particle shifting is off: in a disordered or clumped particle set, "
                 "--shifting 2 separates close pairs whose pressure oscillation can grow "
                 "whatever the time step.")


def check_finite(stepper, decomp, step, tnow, dt, limit, shifting):
    """Raises SimulationError naming the first stage (over all ranks) that left a non-finite
    value in this step (collective)."""
    order = list(stepper.causes)
    local = order.index(stepper.bad_stage) if stepper.bad_stage in order else len(order)
    first = int(decomp.allmin(local))
    if first < len(order):
        stage = order[first]
        what = {"runaway": "a runaway particle in the 'predict' stage",
                "thrown": "a fluid particle thrown out of the domain by the end of the step"
                }.get(stage, f"non-finite values after the '{stage}' stage")
        raise SimulationError(
            f"the flow blew up at step {step}, t = {tnow:.6g} s: {what}; dt was {dt:.3g} s "
            f"({limit}). Likely cause: {stepper.causes[stage]}. "
            "Try a smaller --courant or --dt, or --retry-half-dt N to retry such a step with "
            "half the time step." + SHIFTING_HINT * (shifting == 0.0))


def run(case, params, output, summary_path=None, quiet=False, comm=None, restart=None,
        checkpoint_interval=None, retry_half_dt=0):
    """Runs ``case`` with ``params``; writes HDF5 to ``output`` and the summary JSON; returns
    the summary dict. Raises ConfigError for bad input, PressureSolveError if a solve fails and
    SimulationError on a blow-up (the partial output is then kept as FILE.partial with status
    'failed'). Checkpoints go to FILE.checkpoint.h5 every ``checkpoint_interval`` seconds of
    simulated time (default t_end / 10; 0: none) and at the end; ``restart``: a checkpoint
    to continue from (any number of ranks; the output then holds the histories from t = 0
    and the snapshots from the restart on). ``retry_half_dt``: a step that blows up or whose
    pressure solve fails is taken again with half the time step, up to this many times (one
    rank only)."""
    from .pressure import PressureSolver
    from petsc4py import PETSc
    comm = comm or PETSc.COMM_WORLD
    if retry_half_dt and comm.getSize() > 1:
        raise ConfigError(f"--retry-half-dt {retry_half_dt}: works on one rank only for now (a "
                          "distributed step moves particles between ranks); run without it or "
                          "on one rank")
    wall0 = time.perf_counter()
    timer = StageTimer()
    root = comm.getRank() == 0
    progress = Progress(quiet or not root)
    t = time.perf_counter()
    scene = build_scene(case, params)           # every rank builds the same scene ...
    x_start = scene.particles.x.copy()         # where moving wall groups start (law X = 0)
    x_lists = None
    if restart is not None:
        saved, parts, hist = ckpt.read(restart, case.NAME)
        ckpt.check_parameters(saved["parameters"], params, restart)
        if scene.t_end <= float(saved["time"]) * (1.0 + 1e-12):
            raise ConfigError(f"--restart {restart!r} is at t = {saved['time']:.6g} s, not before "
                              f"--t-end {scene.t_end:g} s: give a later --t-end to go on")
        built = scene.particles
        scene.particles, x_lists = ckpt.restore(built, parts)
        x_start = x_start[np.isin(built.gid, scene.particles.gid)]
        for (_, law), w in zip(scene.wall_motion or (), saved["laws"]):
            if w is not None:
                law.set_warm_state(w)
    counts = {"n_fluid": scene.particles.n_fluid, "n_wall": scene.particles.n_wall,
              "n_dummy": scene.particles.n_dummy}
    # ... and keeps its slab (ghost layer: the widest stencil, the pressure rows' R_i + 2h)
    decomp = Decomposition(comm if comm.getSize() > 1 else None,
                           width=scene.numerics.stencil_radius(scene.dx) * (1.0 + 1e-9))
    carry = {"x_start": x_start} if x_lists is None else {"x_start": x_start, "x_lists": x_lists}
    local, carry = decomp.distribute(scene.particles, carry)
    timer.add("build", time.perf_counter() - t)
    log = (lambda m: print(m, file=sys.stderr)) if root else (lambda m: None)
    solver = PressureSolver(comm, log=log)
    stepper = Stepper(scene, solver, timer, decomp=decomp, particles=local,
                      x_wall0=carry["x_start"])
    if checkpoint_interval is None:
        checkpoint_interval = scene.t_end / 10.0
    chk_path = ckpt.checkpoint_path(output)
    petsc_opts = " ".join(f"-{k} {v}".strip() for k, v in user_options().items())
    # rank 0's record for all (git and /proc read once, not on every rank after MPI started)
    prov = decomp.bcast(provenance(ranks=comm.getSize(), petsc_options=petsc_opts)
                        if root else None)
    meta = {"case": case.NAME, "version": __version__, "provenance": prov, "parameters": params,
            "numerics": dataclasses.asdict(scene.numerics),
            "petsc_options": petsc_opts, "ranks": comm.getSize(), **counts, "dx": scene.dx, "rho0": scene.rho0,
            "gravity": list(scene.gravity), "ksp_type": solver.ksp_type, "pc_type": solver.pc_type,
            "time_scale": scene.time_scale, "t_end": scene.t_end, "stages": stepper.stages,
            "free_surface_detector": scene.free_surface, "info": scene.info}
    if summary_path and root and os.path.exists(summary_path):
        os.remove(summary_path)
    if restart is not None:
        meta.update(restarted_from=os.path.abspath(restart), restart_time=float(saved["time"]),
                    restart_step=int(saved["step"]))
    writer = RunWriter(output, meta, probe_names=tuple(scene.probes), decomp=decomp)
    stats_all = []
    solve_rows = []
    history = {"time": []}
    history.update({k: [] for k in scene.probes})
    step_rows = []
    lost = 0
    last_lost_warning = 0
    retried = []          # steps taken again with half the time step (--retry-half-dt)
    initial_counters = {}  # the t = 0 solve's counters (its pressure system's, its solve's)

    def check_options():
        # every PETSc option given must have been read by the first pressure solve (PC set-up
        # included); one that was not is a typo or does not fit the chosen method
        unused = [o for o in unused_options() if not o.startswith("-isph_fallback_")]
        if unused:
            raise ConfigError(
                f"PETSc option(s) {' '.join(unused)} given but not read by any PETSc object in "
                f"the first pressure solve (ksp {solver.ksp_type}, pc {solver.pc_type}): "
                "misspelt, or not an option of this method or preconditioner. Check the "
                "spelling (-help lists PETSc's options); the run was stopped there.")

    options_checked = []

    def record(step, tnow, stats):
        if not options_checked:        # this process's first solve (a restart's too)
            check_options()
            options_checked.append(True)
        stats_all.append(stats)
        solve_rows.append({**stats.as_dict(), "step": step, "time": tnow})
        writer.append_solve(step, tnow, stats)
        writer.append_probes(tnow, stepper.probe_values)
        history["time"].append(tnow)
        for k, v in stepper.probe_values.items():
            history[k].append(v)

    try:
        progress(f"{case.NAME}: {counts['n_fluid']} fluid, {counts['n_wall']} wall, "
                 f"{counts['n_dummy']} dummy particles, dx = {scene.dx:g} m; ksp "
                 f"{solver.ksp_type}, pc {solver.pc_type}; t_end {scene.t_end:g} s"
                 + (f"; {comm.getSize()} ranks" if comm.getSize() > 1 else ""), force=True)
        if scene.t_end > 0:
            progress("stages per step: " + " -> ".join(stepper.stages), force=True)
        snap_dt = scene.snapshot_every or (scene.t_end / 40.0 if scene.t_end > 0 else 0.0)
        if restart is None:
            stats = stepper.initial_solve()
            t = time.perf_counter()
            initial_counters.update(system_counters(stepper.last_system, decomp),
                                    krylov_failures=int(not stats.krylov_converged),
                                    direct_fallbacks=int(stats.direct_fallback))
            record(0, 0.0, stats)
            writer.write_snapshot(0, 0.0, stepper.particles,
                                  extra={"row_type": stepper.last_system.row_type})
            writer.flush()
            timer.add("output", time.perf_counter() - t)
            progress(f"step 0  t = 0 s  initial pressure solve: {stats.iterations} iterations "
                     f"({stats.reason_name}), true residual {stats.true_residual_norm:.2e}",
                     force=True)
            tnow, step = 0.0, 0
            next_snap = snap_dt
        else:
            # the interrupted run's state and histories, then on as it would have gone
            stepper.resume(carry["x_lists"])
            tnow, step = float(saved["time"]), int(saved["step"])
            next_snap = float(saved["next_snapshot"]) if snap_dt > 0 else np.inf
            lost, last_lost_warning = int(saved["lost"]), int(saved["last_lost_warning"])
            initial_counters.update(json.loads(saved.get("initial_counters", "{}")))
            retried[:] = json.loads(saved.get("retried", "[]"))
            stats_all[:], solve_rows[:], step_rows[:] = ckpt.replay(hist, writer, history,
                                                                    SolveStats)
            progress(f"restarted from {restart} at step {step}, t = {tnow:.6g} s", force=True)
        next_chk = tnow + checkpoint_interval if checkpoint_interval > 0 else np.inf

        def save_checkpoint():
            t = time.perf_counter()
            laws = [law.warm_state() if hasattr(law, "warm_state") else None
                    for _, law in (scene.wall_motion or ())]
            ckpt.write(chk_path, decomp, stepper.particles, stepper.nbr_x,
                       {"case": case.NAME, "version": __version__, "time": tnow, "step": step,
                        "ranks": comm.getSize(), "parameters": params,
                        "petsc_options": meta["petsc_options"], "next_snapshot": next_snap,
                        "lost": lost, "last_lost_warning": last_lost_warning, "laws": laws,
                        "initial_counters": initial_counters, "retried": retried,
                        "checkpoint_interval": checkpoint_interval},
                       ckpt.columns(solve_rows, history, step_rows))
            writer.checkpoint = (chk_path, tnow)      # named when a later write fails
            timer.add("checkpoint", time.perf_counter() - t)
        loop0 = time.perf_counter()
        dt_gravity = gravity_dt(scene)
        while tnow < scene.t_end * (1.0 - 1e-12):
            dt, limit = time_step(scene, stepper.particles, stepper.fluid, decomp)
            if tnow + dt > scene.t_end:
                dt = scene.t_end - tnow
            saved = stepper.save_state() if retry_half_dt else None
            halvings = 0
            while True:
                try:
                    stats = stepper.advance(dt, step + 1, tnow)
                    check_finite(stepper, decomp, step + 1, tnow + dt, dt, limit, scene.shifting)
                    break
                except (SimulationError, PressureSolveError) as e:
                    if halvings >= retry_half_dt:
                        if halvings:
                            raise type(e)(f"{e} (the step failed also with dt halved {halvings} "
                                          f"time(s), to {dt:.3g} s)") from None
                        raise
                    stepper.restore_state(saved)
                    halvings += 1
                    dt *= 0.5
                    limit = f"retry {halvings} with dt/2"
                    retried.append(step + 1)
                    log(f"warning: step {step + 1} failed ({e}); --retry-half-dt: taking it again "
                        f"with dt = {dt:.3g} s")
            step += 1
            tnow += dt
            ps = stepper.particles
            fl = stepper.fluid
            if dt < DT_COLLAPSE * dt_gravity and tnow < scene.t_end * (1 - 1e-12):
                umax_now = fluid_speed_max(ps, fl, decomp)
                raise SimulationError(
                    f"the time step collapsed at step {step}, t = {tnow:.6g} s: dt = {dt:.3g} s "
                    f"({limit}), below {DT_COLLAPSE:g} of the gravity limit, with u_max = "
                    f"{umax_now:.3g} m/s (a runaway particle). Try the fixed step (--dt or the "
                    "case's fixed-step option) or a larger --courant.")
            t = time.perf_counter()
            n_out = stepper.step_info.get("lost_particles", 0)
            if n_out:
                if root and (lost == 0 or step - last_lost_warning >= 200):
                    print(f"warning: step {step}: {n_out} fluid particle(s) left the domain "
                          f"{tuple(round(v, 4) for v in scene.domain)} and were removed "
                          f"({lost + n_out} so far; the volume probe shows the loss)",
                          file=sys.stderr)
                    last_lost_warning = step
                lost += n_out
            umax = fluid_speed_max(ps, fl, decomp)
            n_fs = int(np.count_nonzero(ps.free_surface[: ps.n_owned] & fl[: ps.n_owned]))
            # every counter in every row (0 where its stage did not run), this step's own
            row = {"step": step, "time": tnow, "dt": dt, "u_max": umax,
                   "n_free_surface": int(decomp.allsum(n_fs)),
                   **{k: 0 for k in CORRECTION_COUNTERS},
                   **system_counters(stepper.last_system, decomp), **stepper.step_info,
                   "lost_particles": n_out, "lost_particles_so_far": lost,
                   "krylov_failures": int(not stats.krylov_converged),
                   "direct_fallbacks": int(stats.direct_fallback), "retries": halvings}
            step_rows.append(row)
            record(step, tnow, stats)
            writer.append_step(row)
            snap = (snap_dt > 0 and tnow >= next_snap * (1.0 - 1e-9)) or tnow >= scene.t_end * (1 - 1e-12)
            if snap:
                writer.write_snapshot(step, tnow, ps, extra={"row_type": stepper.last_system.row_type})
                while next_snap <= tnow * (1.0 + 1e-9):
                    next_snap += snap_dt if snap_dt > 0 else np.inf
            writer.flush(force=snap)
            timer.add("output", time.perf_counter() - t)
            if tnow >= next_chk * (1.0 - 1e-9) and tnow < scene.t_end * (1 - 1e-12):
                save_checkpoint()
                while next_chk <= tnow * (1.0 + 1e-9):
                    next_chk += checkpoint_interval
            el = time.perf_counter() - loop0
            eta = el / tnow * (scene.t_end - tnow) if tnow > 0 else np.inf
            progress(f"step {step}  t = {tnow:.4g} s ({tnow / scene.time_scale:.3f} t*)  dt = "
                     f"{dt:.3g} s ({limit})  ksp {stats.iterations} it  u_max {umax:.3g} m/s  "
                     f"ETA {_fmt_eta(eta)}", force=tnow >= scene.t_end * (1 - 1e-12))
        if checkpoint_interval > 0 and step > 0:
            save_checkpoint()             # the end state: a later run can go on from here
    except BaseException as e:
        if isinstance(e, WriteError):     # raised on every rank together: name what is kept
            e.checkpoint, e.partial = writer.checkpoint, writer.partial
        writer.close(f"failed: {e}")
        raise
    ps = stepper.particles
    hist = {k: np.asarray(v) for k, v in history.items()}
    # the case's metrics see the whole flow: on rank 0, from the particles gathered by gid
    whole = decomp.gather_particles(ps)
    metrics = scene.metrics(whole, hist) if scene.metrics and root else {}
    metrics = decomp.bcast(metrics)
    its = [s.iterations for s in stats_all]
    # over every pressure solve of the run (t = 0 and the steps before a restart included); a
    # solve the direct LU rescued is a Krylov failure: all_converged means every Krylov solve
    failed = [r["step"] for r, s in zip(solve_rows, stats_all) if not s.krylov_converged]
    rescued = [r["step"] for r, s in zip(solve_rows, stats_all) if s.direct_fallback]
    corrections = correction_summary(step_rows, initial_counters)
    summary = {
        "case": case.NAME, "version": __version__, "provenance": prov, "parameters": params,
        "numerics": dataclasses.asdict(scene.numerics),
        "n_fluid": int(decomp.allsum(ps.n_fluid)), "n_wall": int(decomp.allsum(ps.n_wall)),
        "n_dummy": int(decomp.allsum(ps.n_dummy)),
        "ranks": comm.getSize(), "steps": len(stats_all), "t_end": scene.t_end, "dx": scene.dx,
        "wall_time_s": None, "stage_times_s": None, "stages": stepper.stages,
        "solver": {"ksp_type": solver.ksp_type, "pc_type": solver.pc_type, **solver.tolerances(),
                   "iterations_mean": float(np.mean(its)), "iterations_max": int(np.max(its)),
                   "solves": len(stats_all), "all_converged": not failed,
                   "krylov_failures": len(failed), "krylov_failure_steps": listed_steps(failed),
                   "direct_fallbacks": len(rescued),
                   "direct_fallback_steps": listed_steps(rescued),
                   "reasons": sorted({s.reason_name for s in stats_all}),
                   "true_residual_max": max(s.true_residual_norm for s in stats_all),
                   "nnz_per_row": stats_all[-1].nnz / stats_all[-1].n_rows,
                   "petsc_options": meta["petsc_options"]},
        # the whole run's: every solve's evaluations and row replacements, t = 0 included
        "mls_evaluations": {v: corrections["total"][k] + int(initial_counters.get(k, 0))
                            for k, v in SYSTEM_COUNTERS.items() if v is not None},
        "corrections": corrections,
        "info": scene.info,
        "metrics": metrics,
        "output": os.path.abspath(output),
    }
    if step_rows:
        dts = np.array([r["dt"] for r in step_rows])
        de = np.array([r["density_error_rms"] for r in step_rows])
        summary["time_stepping"] = {
            "dt_min": float(dts.min()), "dt_max": float(dts.max()), "dt_mean": float(dts.mean()),
            "fixed_dt": scene.fixed_dt, "courant": scene.courant,
            "density_error_rms_mean": float(de.mean()),
            "density_error_rms_max": float(de.max()),
            "density_error_max": float(max(r["density_error_max"] for r in step_rows)),
            "wall_guard_moves": corrections["total"]["wall_guard_moves"],
            "lost_particles": lost,
            "u_max": float(max(r["u_max"] for r in step_rows)),
            "retry_half_dt": retry_half_dt, "retries": len(retried),
            "retried_steps": sorted(set(retried))[:100]}
    if decomp.size > 1:
        summary["decomposition"] = {"axis": "xy"[decomp.axis], "rebuilds": decomp.rebuilds,
                                    "recuts": decomp.recuts,
                                    "owned_per_rank": comm.tompi4py().allgather(ps.n_owned)}
    unused = unused_options()
    if unused and root:
        print("warning: PETSc options given but never used (misspelt?): " + " ".join(unused),
              file=sys.stderr)
        summary["unused_petsc_options"] = unused
    summary["stage_times_s"] = timer.as_dict()
    if decomp.size > 1:
        # the slowest rank sets the pace: per stage the maximum over the ranks, and each rank's
        per_rank = comm.tompi4py().allgather(summary["stage_times_s"])
        summary["stage_times_s_per_rank"] = per_rank
        summary["stage_times_s"] = {k: max(r.get(k, 0.0) for r in per_rank) for k in per_rank[0]}
    summary["wall_time_s"] = round(time.perf_counter() - wall0, 6)
    writer.close("complete", {"stage_times_s": summary["stage_times_s"],
                              "wall_time_s": summary["wall_time_s"], "metrics": metrics})
    if summary_path:
        write_summary(summary_path, summary, decomp, writer.checkpoint, output)
    return summary
