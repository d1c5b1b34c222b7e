"""The run: builds the scene, owns the (future) time loop, output, progress and the summary."""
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
from .stepper import PressureStep, StageTimer


def spatial_order(x, cell):
    """Particle order by cell rows (y-major, then x): neighbours get nearby row ids, which keeps
    ILU(0) effective (GMRES+ILU at Ny=50: 78 iterations in builder order, 26 sorted) and the
    memory access local."""
    iy = np.floor((x[:, 1] - x[:, 1].min()) / cell).astype(np.int64)
    return np.lexsort((x[:, 0], iy))


def numerics_from(params):
    return Numerics(kernel=params["kernel"], h_factor=params["h_factor"],
                    r_factor=params["r_factor"], n_theta=params["n_theta"], mls=params["mls"],
                    equilibrate=params["equilibrate"])


def build_scene(case, params):
    try:
        scene = case.build(params, numerics_from(params))
    except ValueError as e:
        if isinstance(e, ConfigError):
            raise
        raise ConfigError(str(e)) from None
    if scene.t_end > 0.0:
        raise ConfigError(f"--t-end {scene.t_end:g}: time stepping is not available yet in this "
                          "version (the projection stepper is the next milestone); use --t-end 0 "
                          "for the pressure solve of the initial configuration")
    ps = scene.particles
    scene.particles = ps.take(spatial_order(ps.x, scene.dx))
    return scene


class Progress:
    def __init__(self, quiet, stream=sys.stdout):
        self.quiet = quiet
        self.stream = stream
        self.last = 0.0

    def __call__(self, msg, force=False):
        if self.quiet:
            return
        now = time.perf_counter()
        if force or now - self.last > 2.0:
            print(msg, file=self.stream, flush=True)
            self.last = now


def run(case, params, output, summary_path=None, quiet=False, comm=None):
    """Runs ``case`` with ``params``; writes HDF5 to ``output`` and the summary JSON; returns
    the summary dict. Raises ConfigError for bad input and PressureSolveError if a solve fails
    (the partial output is then kept as FILE.partial with status 'failed')."""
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
    meta = {"case": case.NAME, "version": __version__, "parameters": params,
            "petsc_options": " ".join(f"-{k} {v}".strip() for k, v in user_options().items()),
            "ranks": comm.getSize(), "n_fluid": ps.n_fluid, "n_wall": ps.n_wall,
            "n_dummy": ps.n_dummy, "dx": scene.dx, "rho0": scene.rho0,
            "gravity": list(scene.gravity), "ksp_type": solver.ksp_type, "pc_type": solver.pc_type,
            "info": scene.info}
    if summary_path and os.path.exists(summary_path):
        os.remove(summary_path)
    writer = RunWriter(output, meta, probe_names=tuple(scene.probes))
    step = PressureStep(scene, solver, timer)
    stats_all = []
    try:
        progress(f"{case.NAME}: {ps.n_fluid} fluid, {ps.n_wall} wall, {ps.n_dummy} dummy particles, "
                 f"dx = {scene.dx:g} m; ksp {solver.ksp_type}, pc {solver.pc_type}", force=True)
        stats = step.hydrostatic_solve()
        stats_all.append(stats)
        t = time.perf_counter()
        probes = {k: f(ps) for k, f in scene.probes.items()}
        timer.add("probes", time.perf_counter() - t)
        progress(f"step 0  t = 0 s  pressure solve: {stats.iterations} iterations "
                 f"({stats.reason_name}), true residual {stats.true_residual_norm:.2e}", force=True)
        t = time.perf_counter()
        system = step.last_system
        writer.write_snapshot(0, 0.0, ps, extra={"row_type": system.row_type})
        writer.append_solve(0, 0.0, stats)
        writer.append_probes(0.0, probes)
        writer.flush()
        timer.add("output", time.perf_counter() - t)
    except BaseException as e:
        writer.close(f"failed: {e}")
        raise
    metrics = scene.metrics(ps) if scene.metrics else {}
    its = [s.iterations for s in stats_all]
    summary = {
        "case": case.NAME, "version": __version__, "parameters": params,
        "n_fluid": ps.n_fluid, "n_wall": ps.n_wall, "n_dummy": ps.n_dummy,
        "ranks": comm.getSize(), "steps": len(stats_all), "t_end": scene.t_end, "dx": scene.dx,
        "wall_time_s": None, "stage_times_s": None,
        "solver": {"ksp_type": solver.ksp_type, "pc_type": solver.pc_type, **solver.tolerances(),
                   "iterations_mean": float(np.mean(its)), "iterations_max": int(np.max(its)),
                   "all_converged": all(s.reason > 0 for s in stats_all),
                   "reasons": sorted({s.reason_name for s in stats_all}),
                   "true_residual_max": max(s.true_residual_norm for s in stats_all),
                   "nnz_per_row": stats_all[-1].nnz / stats_all[-1].n_rows,
                   "petsc_options": meta["petsc_options"]},
        "mls_evaluations": step.last_system.mls_counts,
        "pinned_blocks": step.last_system.pinned,
        "metrics": metrics,
        "output": os.path.abspath(output),
    }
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
