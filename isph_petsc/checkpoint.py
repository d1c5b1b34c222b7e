"""Checkpoints: the whole state of a run in one HDF5 file, written atomically, from which
``--restart`` continues on any number of ranks.

Layout (FILE.checkpoint.h5 beside the output; the output's own layout where the two overlap):
  /meta        attributes: format, case, version, time, step, ranks, parameters (JSON),
               petsc_options, next_snapshot, lost, last_lost_warning, laws (JSON: the motion
               laws' warm-start state), checkpoint_interval
  /particles/<field>   every ParticleSet array in gid order, parents as parent_gid, and x_lists
               (the positions of the last neighbour search, so that the restarted step uses
               the same lists: a restart is bitwise in serial)
  /history/solver/<stat>, /history/probes/<name>, /history/steps/<field>   the rows so far
It is written as FILE.checkpoint.h5.tmp and renamed over the previous one, so a kill at any
moment leaves the last complete checkpoint readable, and so does a write that fails (disk full:
the .tmp is removed, WriteError raised on every rank).
"""
import json
import os

import h5py
import numpy as np

from .config import ConfigError
from .parallel import parent_gids
from .particles import ParticleSet
from .paths import GuardedFile, WriteError, agree, os_error_info

# 3: the parameters saved resolved (the case's defaults filled in; 2: None for "the case's")
# 2: /steps lost_particles per step (1: a running total), rescued solves keep PETSc's reason
FORMAT = "isph_petsc-checkpoint-3"
_ARRAYS = ("x", "kind", "vol", "gid", "u", "p", "rho", "normal", "face_normals", "offset",
           "free_surface")


def checkpoint_path(output):
    """The checkpoint file beside ``output``: FILE.checkpoint.h5."""
    return os.path.splitext(os.path.abspath(output))[0] + ".checkpoint.h5"


def write(path, decomp, particles, x_lists, meta, history):
    """Writes the checkpoint of the local ``particles`` (collective: gathered by gid on rank 0,
    which writes). history: {"solver": {stat: list}, "probes": {...}, "steps": {...}}. A write
    that fails (disk full, ...) leaves the previous checkpoint as it was, removes the .tmp and
    raises WriteError on every rank."""
    n = particles.n_owned
    parent_gid = parent_gids(particles)[:n]
    arrays = [getattr(particles, k)[:n] for k in _ARRAYS] + [parent_gid, x_lists[:n]]
    gathered = decomp.gather_by_gid(particles.gid[:n], *arrays)
    failed = None
    if gathered is not None:                  # rank 0
        tmp = path + ".tmp"
        try:
            _write_file(tmp, meta, gathered, history)
            os.replace(tmp, path)
        except OSError as e:
            failed = os_error_info(e)
            try:
                os.remove(tmp)
            except OSError:
                pass
    failed = agree(decomp, failed)
    if failed is not None:
        raise WriteError("checkpoint", path, *failed,
                         when=f"while writing the checkpoint at step {meta['step']}, t = "
                              f"{meta['time']:.6g} s")


def _write_file(tmp, meta, gathered, history):
    """The checkpoint file ``tmp``, on disk; OSError if any write failed (through the guard:
    HDF5 never sees the error and closes cleanly)."""
    guarded = GuardedFile(tmp)
    try:
        with h5py.File(guarded, "w") as f:
            meta_group = f.create_group("meta")
            meta_group.attrs["format"] = FORMAT
            for k, v in meta.items():
                meta_group.attrs[k] = (v if isinstance(v, (int, float, str, np.number))
                                       else json.dumps(v))
            particle_group = f.create_group("particles")
            for k, a in zip(_ARRAYS + ("parent_gid", "x_lists"), gathered):
                particle_group.create_dataset(k, data=a.astype(np.int8) if a.dtype == bool else a)
            history_group = f.create_group("history")
            for group, group_columns in history.items():
                rows_group = history_group.create_group(group)
                for k, values in group_columns.items():
                    rows_group.create_dataset(k, data=np.asarray(values))
        guarded.fsync()                  # on disk before it replaces the previous one
    finally:
        guarded.close()
    if guarded.error is not None:
        raise guarded.error


def read(path, case_name):
    """The checkpoint's meta, particle arrays (gid order) and history; a clear ConfigError
    for a missing, foreign or corrupt file."""
    if not os.path.exists(path):
        raise ConfigError(f"--restart {path!r}: no such file (a run writes FILE.checkpoint.h5 "
                          "beside its output every --checkpoint-interval seconds)")
    try:
        with h5py.File(path, "r") as f:
            meta = dict(f["meta"].attrs)
            found = meta.get("format")
            if (isinstance(found, str) and found.startswith("isph_petsc-checkpoint-")
                    and found != FORMAT):
                raise ConfigError(f"--restart {path!r} was written by another version of "
                                  f"isph_petsc (format {found!r}; this one reads {FORMAT!r}): "
                                  "run the case again from the start")
            if found != FORMAT:
                raise ConfigError(f"--restart {path!r} is not an isph_petsc checkpoint (format "
                                  f"{found!r}); give the FILE.checkpoint.h5 of a run")
            parts = {k: f["particles"][k][...] for k in f["particles"]}
            history = {group: {k: f["history"][group][k][...] for k in f["history"][group]}
                       for group in f["history"]}
    except ConfigError:
        raise
    except (OSError, KeyError) as e:
        raise ConfigError(f"--restart {path!r}: unreadable or incomplete checkpoint ({e}); use "
                          "an earlier one or start the run again") from None
    if meta["case"] != case_name:
        raise ConfigError(f"--restart {path!r} is a checkpoint of case {meta['case']!r}, not "
                          f"{case_name!r}: run it as `isph-petsc run {meta['case']} --restart "
                          "...`")
    meta["parameters"] = json.loads(meta["parameters"])
    meta["laws"] = json.loads(meta.get("laws", "[]"))
    return meta, parts, history


def check_parameters(saved, given, path):
    """The restarted run must be the same run: every parameter but the end time, the output
    schedule and the checkpoint interval as saved."""
    free = {"t_end", "snapshot_every"}
    given = json.loads(json.dumps(given))       # as saved (tuples become lists)
    diff = [k for k in sorted(set(saved) | set(given)) if k not in free
            and saved.get(k) != given.get(k)]
    if diff:
        show = ", ".join(f"--{k.replace('_', '-')} {given.get(k)!r} (checkpoint: {saved.get(k)!r})"
                         for k in diff)
        raise ConfigError(f"--restart {path!r} was written with other parameters: {show}. "
                          "Restart with the checkpoint's parameters (only --t-end and "
                          "--snapshot-every may change)")


def restore(particles, parts):
    """The built scene's ``particles`` (in the build order) with the checkpoint's state:
    particles lost before the checkpoint are dropped, the rest take every saved field (kinds
    and parents too: a piston's sweep changes them). Returns (new ParticleSet, x_lists)."""
    gid = parts["gid"]
    saved_row = np.searchsorted(gid, particles.gid)
    present = ((saved_row < gid.size)
               & (gid[np.minimum(saved_row, gid.size - 1)] == particles.gid))
    if np.count_nonzero(present) != gid.size:
        raise ConfigError("--restart: the checkpoint's particles do not belong to this scene "
                          f"({gid.size} saved, {np.count_nonzero(present)} found); restart with "
                          "the checkpoint's parameters")
    keep = np.flatnonzero(present)
    rows = saved_row[keep]           # checkpoint row of each kept particle, in build order
    fields = {k: parts[k][rows] for k in _ARRAYS}
    fields["free_surface"] = fields["free_surface"].astype(bool)
    parent_gid = parts["parent_gid"][rows]
    parent = np.full(keep.size, -1, np.int64)
    with_parent = np.flatnonzero(parent_gid >= 0)
    order = np.argsort(fields["gid"])
    parent[with_parent] = order[np.searchsorted(fields["gid"][order], parent_gid[with_parent])]
    return ParticleSet(**fields, parent=parent), parts["x_lists"][rows]


def columns(solve_rows, probes, step_rows):
    """The run's histories as columns for ``write``: per pressure solve, per probe sample, per
    time step (a step's keys are the same all run long; a missing one is written as 0)."""
    solver = {}
    if solve_rows:
        for k in solve_rows[0]:
            values = [row[k] for row in solve_rows]
            solver[k] = np.array(values, dtype="S80") if k == "reason_name" else values
    keys = sorted({k for row in step_rows for k in row})
    steps = {k: [row.get(k, 0) for row in step_rows] for k in keys}
    return {"solver": solver, "probes": dict(probes), "steps": steps}


def replay(history, writer, probes, stats_type):
    """The saved histories back into the runner's lists and the new output file's queues.
    Returns (solve stats, solve rows, step rows); ``probes`` (the runner's dict of lists) is
    extended in place. stats_type: the SolveStats class."""
    from dataclasses import fields
    solver = history.get("solver", {})
    names = [f.name for f in fields(stats_type)]
    stats, rows = [], []
    for i in range(len(solver.get("step", []))):
        row = {k: (solver[k][i].decode() if k == "reason_name" else solver[k][i].item())
               for k in solver}
        # a field added since the checkpoint was written keeps its default
        stat = stats_type(**{k: row[k] for k in names if k in row})
        stats.append(stat)
        rows.append(row)
        writer.append_solve(int(row["step"]), float(row["time"]), stat)
    probe_columns = history.get("probes", {})
    for i in range(len(probe_columns.get("time", []))):
        values = {k: float(probe_columns[k][i]) for k in probe_columns}
        for k, v in values.items():
            probes.setdefault(k, []).append(v)
        writer.append_probes(values.pop("time"), values)
    steps = history.get("steps", {})
    step_rows = []
    for i in range(len(steps.get("step", []))):
        row = {k: steps[k][i].item() for k in steps}
        step_rows.append(row)
        writer.append_step(row)
    return stats, rows, step_rows


# ---------------------------------------------------------------------------------------------
# Restart orchestration: what the runner asks of a checkpoint
# ---------------------------------------------------------------------------------------------

class ResumePoint:
    """A checkpoint read for ``--restart``: its meta (``saved``), the scene's particles with
    the checkpoint's state (``particles``, in the build order), the positions of the
    interrupted step's neighbour search (``x_lists``), the moving walls' start positions of
    the kept particles (``x_start``) and the histories (``history``)."""

    def __init__(self, path, case_name, params, scene, x_start):
        saved, parts, self.history = read(path, case_name)
        check_parameters(saved["parameters"], params, path)
        if scene.t_end <= float(saved["time"]) * (1.0 + 1e-12):
            raise ConfigError(f"--restart {path!r} is at t = {saved['time']:.6g} s, not before "
                              f"--t-end {scene.t_end:g} s: give a later --t-end to go on")
        self.path, self.saved = path, saved
        built = scene.particles
        self.particles, self.x_lists = restore(built, parts)
        self.x_start = x_start[np.isin(built.gid, self.particles.gid)]
        self.time, self.step = float(saved["time"]), int(saved["step"])
        # the motion laws' warm-start state (a piston's last position solve)
        for group, warm in zip(scene.wall_groups, saved["laws"]):
            group.set_warm_state(warm)

    def meta(self):
        """The output's /meta entries naming the restart."""
        return {"restarted_from": os.path.abspath(self.path), "restart_time": self.time,
                "restart_step": self.step}

    def next_snapshot(self, snapshot_every):
        """The simulated time of the next snapshot the interrupted run would have written."""
        return float(self.saved["next_snapshot"]) if snapshot_every > 0 else np.inf

    def replay_into(self, record, writer, stats_type):
        """The saved histories and counters into the run's record and the new output's
        queues (record: a run_summary.RunRecord)."""
        saved = self.saved
        record.lost = int(saved["lost"])
        record.last_lost_warning = int(saved["last_lost_warning"])
        record.initial_counters.update(json.loads(saved.get("initial_counters", "{}")))
        record.retried[:] = json.loads(saved.get("retried", "[]"))
        record.stats[:], record.solve_rows[:], record.step_rows[:] = replay(
            self.history, writer, record.history, stats_type)


def save_run(path, run, t_now, step, next_snapshot):
    """Writes the checkpoint of ``run`` (a runner.Run) at step ``step``, t = ``t_now`` s
    (collective)."""
    stepper, record = run.stepper, run.record
    laws = [group.warm_state() for group in run.scene.wall_groups]
    write(path, run.decomp, stepper.particles, stepper.nbr_x,
          {"case": run.case.NAME, "version": run.meta["version"], "time": t_now, "step": step,
           "ranks": run.comm.getSize(), "parameters": run.params,
           "petsc_options": run.meta["petsc_options"], "next_snapshot": next_snapshot,
           "lost": record.lost, "last_lost_warning": record.last_lost_warning, "laws": laws,
           "initial_counters": record.initial_counters, "retried": record.retried,
           "checkpoint_interval": run.checkpoint_interval},
          columns(record.solve_rows, record.history, record.step_rows))
