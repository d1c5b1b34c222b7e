"""The run: builds the scene, owns the time loop, time-step control, output schedule, progress
(step, t, dt, solver iterations, ETA; at most every 2 s) and the summary."""
import dataclasses
import json
import os
import sys
import time

import numpy as np

from . import __version__
from .config import ConfigError
from .output import RunWriter
from .petsc_setup import unused_options, user_options
from .pressure_system import Numerics
from .stepper import StageTimer, Stepper


def spatial_order(x, cell):
    """Particle order by cell rows (y-major, then x): neighbours get nearby row ids, which keeps
    ILU(0) effective (GMRES+ILU at Ny=50: 78 iterations in builder order, 26 sorted) and the
    memory access local."""
    iy = np.floor((x[:, 1] - x[:, 1].min()) / cell).astype(np.int64)
    return np.lexsort((x[:, 0], iy))


def numerics_from(params):
    return Numerics(kernel=params["kernel"], h_factor=params["h_factor"],
                    r_factor=params["r_factor"], n_theta=params["n_theta"] or 8, mls=params["mls"],
                    equilibrate=params["equilibrate"], centre=params["centre"] or "mls",
                    surface_linear=params.get("surface_mls") == "linear",
                    waterline_dirichlet=bool(params.get("waterline_dirichlet")))


# common parameters that, when given, replace the scene attribute of the same name
SCENE_OVERRIDES = ("shifting", "gradient", "free_slip", "clamp_negative_pressure", "free_surface",
                   "snapshot_every", "nu", "gamma")
DT_COLLAPSE = 1e-4    # an adaptive dt below this fraction of 0.25 sqrt(dx/g) means a runaway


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
    return scene


def gravity_dt(scene):
    """The gravity limit 0.25 sqrt(dx/|g|) of the time step (inf without gravity)."""
    g = float(np.hypot(*scene.gravity))
    return 0.25 * np.sqrt(scene.dx / g) if g > 0 else np.inf


def time_step(scene, ps, fluid):
    """dt = min(courant dx/|u|max, 0.125 dx^2/nu, 0.25 sqrt(dx/|g|)) (isph_r_method.md 5), or
    the scene's fixed dt."""
    if scene.fixed_dt is not None:
        return scene.fixed_dt, "fixed"
    cands = {"gravity": gravity_dt(scene)}
    umax = float(np.sqrt((ps.u[fluid] ** 2).sum(axis=1).max())) if fluid.any() else 0.0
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


def run(case, params, output, summary_path=None, quiet=False, comm=None):
    """Runs ``case`` with ``params``; writes HDF5 to ``output`` and the summary JSON; returns
    the summary dict. Raises ConfigError for bad input, PressureSolveError if a solve fails and
    SimulationError on a blow-up (the partial output is then kept as FILE.partial with status
    'failed')."""
    from .pressure import PressureSolver
    from petsc4py import PETSc
    comm = comm or PETSc.COMM_WORLD
    if comm.getSize() > 1:
        raise ConfigError(f"this version runs on one rank (got {comm.getSize()}); distributed "
                          "runs arrive with the MPI decomposition. Run without mpirun.")
    wall0 = time.perf_counter()
    timer = StageTimer()
    progress = Progress(quiet)
    t = time.perf_counter()
    scene = build_scene(case, params)
    timer.add("build", time.perf_counter() - t)
    ps = scene.particles
    solver = PressureSolver(comm, log=lambda m: print(m, file=sys.stderr))
    stepper = Stepper(scene, solver, timer)
    meta = {"case": case.NAME, "version": __version__, "parameters": params,
            "numerics": dataclasses.asdict(scene.numerics),
            "petsc_options": " ".join(f"-{k} {v}".strip() for k, v in user_options().items()),
            "ranks": comm.getSize(), "n_fluid": ps.n_fluid, "n_wall": ps.n_wall,
            "n_dummy": ps.n_dummy, "dx": scene.dx, "rho0": scene.rho0,
            "gravity": list(scene.gravity), "ksp_type": solver.ksp_type, "pc_type": solver.pc_type,
            "time_scale": scene.time_scale, "t_end": scene.t_end, "stages": stepper.stages,
            "free_surface_detector": scene.free_surface, "info": scene.info}
    if summary_path and os.path.exists(summary_path):
        os.remove(summary_path)
    writer = RunWriter(output, meta, probe_names=tuple(scene.probes))
    stats_all = []
    history = {"time": []}
    history.update({k: [] for k in scene.probes})
    step_rows = []
    lost = 0
    last_lost_warning = 0

    def record(step, tnow, stats):
        stats_all.append(stats)
        writer.append_solve(step, tnow, stats)
        writer.append_probes(tnow, stepper.probe_values)
        history["time"].append(tnow)
        for k, v in stepper.probe_values.items():
            history[k].append(v)

    try:
        progress(f"{case.NAME}: {ps.n_fluid} fluid, {ps.n_wall} wall, {ps.n_dummy} dummy particles, "
                 f"dx = {scene.dx:g} m; ksp {solver.ksp_type}, pc {solver.pc_type}; t_end "
                 f"{scene.t_end:g} s", force=True)
        if scene.t_end > 0:
            progress("stages per step: " + " -> ".join(stepper.stages), force=True)
        stats = stepper.initial_solve()
        t = time.perf_counter()
        record(0, 0.0, stats)
        writer.write_snapshot(0, 0.0, scene.particles,
                              extra={"row_type": stepper.last_system.row_type})
        writer.flush()
        timer.add("output", time.perf_counter() - t)
        progress(f"step 0  t = 0 s  initial pressure solve: {stats.iterations} iterations "
                 f"({stats.reason_name}), true residual {stats.true_residual_norm:.2e}", force=True)
        tnow, step = 0.0, 0
        snap_dt = scene.snapshot_every or (scene.t_end / 40.0 if scene.t_end > 0 else 0.0)
        next_snap = snap_dt
        loop0 = time.perf_counter()
        dt_gravity = gravity_dt(scene)
        while tnow < scene.t_end * (1.0 - 1e-12):
            ps = scene.particles
            dt, limit = time_step(scene, ps, stepper.fluid)
            if tnow + dt > scene.t_end:
                dt = scene.t_end - tnow
            stats = stepper.advance(dt, step + 1, tnow)
            step += 1
            tnow += dt
            ps = scene.particles
            fl = stepper.fluid
            if not (np.isfinite(ps.x[fl]).all() and np.isfinite(ps.u[fl]).all()):
                raise SimulationError(
                    f"the flow blew up at step {step}, t = {tnow:.6g} s (non-finite velocity or "
                    f"position); dt was {dt:.3g} s ({limit}). Try a smaller --courant or --dt.")
            if dt < DT_COLLAPSE * dt_gravity and tnow < scene.t_end * (1 - 1e-12):
                umax_now = float(np.sqrt((ps.u[fl] ** 2).sum(axis=1).max()))
                raise SimulationError(
                    f"the time step collapsed at step {step}, t = {tnow:.6g} s: dt = {dt:.3g} s "
                    f"({limit}), below {DT_COLLAPSE:g} of the gravity limit, with u_max = "
                    f"{umax_now:.3g} m/s (a runaway particle). Try the fixed step (--dt or the "
                    "case's fixed-step option) or a larger --courant.")
            t = time.perf_counter()
            if scene.domain is not None:
                n_out = stepper.drop_fluid_outside(scene.domain)
                if n_out:
                    if lost == 0 or step - last_lost_warning >= 200:
                        print(f"warning: step {step}: {n_out} fluid particle(s) left the domain "
                              f"{tuple(round(v, 4) for v in scene.domain)} and were removed "
                              f"({lost + n_out} so far; the volume probe shows the loss)",
                              file=sys.stderr)
                        last_lost_warning = step
                    lost += n_out
                    ps = scene.particles
                    fl = stepper.fluid
            umax = float(np.sqrt((ps.u[fl] ** 2).sum(axis=1).max()))
            row = {"step": step, "time": tnow, "dt": dt, "u_max": umax,
                   "n_free_surface": int(np.count_nonzero(ps.free_surface & fl)),
                   "pinned_blocks": int(stepper.last_system.pinned), "lost_particles": lost,
                   **stepper.step_info}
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
            el = time.perf_counter() - loop0
            eta = el / tnow * (scene.t_end - tnow) if tnow > 0 else np.inf
            progress(f"step {step}  t = {tnow:.4g} s ({tnow / scene.time_scale:.3f} t*)  dt = "
                     f"{dt:.3g} s ({limit})  ksp {stats.iterations} it  u_max {umax:.3g} m/s  "
                     f"ETA {_fmt_eta(eta)}", force=tnow >= scene.t_end * (1 - 1e-12))
    except BaseException as e:
        writer.close(f"failed: {e}")
        raise
    ps = scene.particles
    hist = {k: np.asarray(v) for k, v in history.items()}
    metrics = scene.metrics(ps, hist) if scene.metrics else {}
    its = [s.iterations for s in stats_all]
    summary = {
        "case": case.NAME, "version": __version__, "parameters": params,
        "numerics": dataclasses.asdict(scene.numerics),
        "n_fluid": ps.n_fluid, "n_wall": ps.n_wall, "n_dummy": ps.n_dummy,
        "ranks": comm.getSize(), "steps": len(stats_all), "t_end": scene.t_end, "dx": scene.dx,
        "wall_time_s": None, "stage_times_s": None, "stages": stepper.stages,
        "solver": {"ksp_type": solver.ksp_type, "pc_type": solver.pc_type, **solver.tolerances(),
                   "iterations_mean": float(np.mean(its)), "iterations_max": int(np.max(its)),
                   "all_converged": all(s.reason > 0 for s in stats_all),
                   "reasons": sorted({s.reason_name for s in stats_all}),
                   "true_residual_max": max(s.true_residual_norm for s in stats_all),
                   "nnz_per_row": stats_all[-1].nnz / stats_all[-1].n_rows,
                   "direct_fallbacks": solver.fallbacks,
                   "petsc_options": meta["petsc_options"]},
        "mls_evaluations": stepper.last_system.mls_counts,
        "pinned_blocks": stepper.last_system.pinned,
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
            "wall_guard_moves": int(sum(r.get("wall_guard_moves", 0) for r in step_rows)),
            "lost_particles": lost,
            "u_max": float(max(r["u_max"] for r in step_rows))}
    unused = unused_options()
    if unused:
        print("warning: PETSc options given but never used (misspelt?): " + " ".join(unused),
              file=sys.stderr)
        summary["unused_petsc_options"] = unused
    summary["stage_times_s"] = timer.as_dict()
    summary["wall_time_s"] = round(time.perf_counter() - wall0, 6)
    writer.close("complete", {"stage_times_s": summary["stage_times_s"],
                              "wall_time_s": summary["wall_time_s"], "metrics": metrics})
    if summary_path:
        tmp = summary_path + ".tmp"
        os.makedirs(os.path.dirname(os.path.abspath(summary_path)), exist_ok=True)
        with open(tmp, "w") as f:
            json.dump(summary, f, indent=2)
        os.replace(tmp, summary_path)
    return summary
