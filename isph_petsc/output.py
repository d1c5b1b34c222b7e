"""HDF5 output (one layout for results and, later, checkpoints) with an XDMF sidecar for ParaView.

Layout:
  /meta                  attributes: case, version, status (running|complete|failed: ...),
                         time, step, ranks, petsc_options, parameters (JSON), counts
  /snapshots/NNNNNN/     position (n,2), velocity (n,2), pressure, density, kind, free_surface,
                         gid, row_type; attributes time, step
  /particles/<field>     hard links to the latest snapshot's datasets
  /solver/<stat>         one entry per pressure solve: step, time, iterations, reason, ...
  /probes/time, /probes/<name>   one entry per pressure solve
  /steps/<field>         one entry per time step: step, time, dt, u_max, n_free_surface,
                         density_error_rms/max, wall_guard_moves, uncorrected_gradients, ...
The file is written as FILE.partial; per-step rows are queued and written with a flush at least
every FLUSH_EVERY_S of wall time and at every snapshot, so a killed run leaves a readable file
(all but the last second of history) that is not mistaken for a result; it is renamed to FILE
when the run completes.
"""
import json
import os
import time as time_mod

import h5py
import numpy as np

from .paths import (GuardedFile, WriteError, _remove_quietly, agree, fix, os_error_info, show,
                    write_text_atomic)

FLUSH_EVERY_S = 1.0
SNAPSHOT_FIELDS = {"position": "x", "velocity": "u", "pressure": "p", "density": "rho",
                   "kind": "kind", "free_surface": "free_surface", "gid": "gid"}
SOLVER_FIELDS = ("step", "time", "iterations", "reason", "residual_norm", "true_residual_norm",
                 "rhs_norm", "setup_time_s", "solve_time_s", "n_rows", "nnz", "direct_fallback")
SOLVER_INT_FIELDS = ("step", "iterations", "reason", "n_rows", "nnz", "direct_fallback")


class RunWriter:
    """Writes one run's file. With a Decomposition on several ranks, rank 0 writes and every
    rank takes part in write_snapshot (the particles are gathered by gid; a rank owning no
    particle sends an empty block, so nothing hangs); the other calls are no-ops elsewhere.
    Snapshots are in gid order on any number of ranks: one layout.

    A write that fails on rank 0 (disk full, ...) stops the writing there; every rank learns of
    it at the next snapshot, forced flush or the end (one small broadcast each; at once in
    serial) and raises WriteError, naming the file, the cause, the step and ``checkpoint``: the
    last checkpoint written (the runner sets it) or restarted from."""

    def __init__(self, path, meta, probe_names=(), decomp=None):
        from .parallel import Decomposition
        self.decomp = decomp or Decomposition(None, 0.0)     # serial: gid order, no messages
        self.root = self.decomp.rank == 0
        self.path = os.path.abspath(path)
        self.partial = self.path + ".partial"
        self.snapshots = []
        self.checkpoint = ((meta["restarted_from"], float(meta["restart_time"]))
                           if "restarted_from" in meta else None)
        self.error = None          # rank 0: (path, OSError, when) of the first failed write
        self.f = self._file = None
        self._at = (0, 0.0)        # the last step and time queued (for the messages)
        if self.root:
            self._guarded("while creating it", self._create, meta, probe_names)
        try:
            self._sync()
        except WriteError as e:
            self.close(f"failed: {e}")
            raise

    def _create(self, meta, probe_names):
        """Rank 0: the new FILE.partial with its /meta and empty groups."""
        os.makedirs(os.path.dirname(self.path), exist_ok=True)
        # a stale result of an earlier run must not survive next to this run's (partial) output
        for stale in (self.path, os.path.splitext(self.path)[0] + ".xdmf"):
            if os.path.exists(stale):
                os.remove(stale)
        self._file = GuardedFile(self.partial)
        self.f = h5py.File(self._file, "w")
        m = self.f.create_group("meta")
        for k, v in meta.items():
            m.attrs[k] = v if isinstance(v, (int, float, str, np.number)) else json.dumps(v)
        m.attrs["status"] = "running"
        g = self.f.create_group("solver")
        for k in SOLVER_FIELDS:
            dt = np.int64 if k in SOLVER_INT_FIELDS else np.float64
            g.create_dataset(k, shape=(0,), maxshape=(None,), dtype=dt, chunks=(256,))
        p = self.f.create_group("probes")
        for k in ("time",) + tuple(probe_names):
            p.create_dataset(k, shape=(0,), maxshape=(None,), dtype=np.float64, chunks=(256,))
        self.f.create_group("snapshots")
        self.f.create_group("steps")
        self._pending = {}
        self._last_flush = time_mod.perf_counter()

    # ------------------------------------------------------------------ failures
    def _guarded(self, when, fn, *args, path=None):
        """Rank 0: ``fn(*args)`` unless a write failed before; the first OSError (raised, or
        kept by the HDF5 file's guard) is kept with the file and ``when``."""
        if self.error is not None:
            return
        try:
            fn(*args)
        except OSError as e:
            self.error = (path or getattr(e, "filename", None) or self.partial, e, when)
            return
        if self._file is not None and self._file.error is not None:
            self.error = (self.partial, self._file.error, when)

    def _sync(self):
        """Raises WriteError on every rank if a write failed on rank 0 (collective with a
        decomposition of several ranks)."""
        info = None
        if self.root and self.error is not None:
            p, e, when = self.error
            info = (p,) + os_error_info(e) + (when,)
        info = agree(self.decomp, info)
        if info is not None:
            what = "XDMF sidecar" if info[0].endswith(".xdmf") else "output"
            err = WriteError(what, info[0], info[1], info[2], info[3])
            err.checkpoint = self.checkpoint
            raise err

    def _when(self, what):
        """'while writing {what} at step ..., t = ... s', for the messages."""
        step, t = self._at
        return f"while writing {what} at step {step}, t = {t:.6g} s"

    # ------------------------------------------------------------------ writing
    def write_snapshot(self, step, time, particles, extra=None):
        """The owned particles' fields (and ``extra`` per-particle arrays), in gid order, at
        time [s]. Collective with a decomposition."""
        n = particles.n_owned
        data = {d: getattr(particles, a)[:n] for d, a in SNAPSHOT_FIELDS.items()}
        data.update({d: np.asarray(a)[:n] for d, a in (extra or {}).items()})
        got = self.decomp.gather_by_gid(particles.gid[:n], *data.values())
        if self.root:
            self._at = (step, time)
            self._guarded(self._when("the snapshot"), self._write_snapshot, step, time,
                          dict(zip(data, got)))
        self._sync()

    def _write_snapshot(self, step, time, data):
        """Rank 0: the gathered fields as /snapshots/NNNNNN, /particles linked to them."""
        n = data["gid"].shape[0]
        name = f"{step:06d}"
        g = self.f["snapshots"].create_group(name)
        g.attrs["time"] = time
        g.attrs["step"] = step
        for dname, a in data.items():
            g.create_dataset(dname, data=a.astype(np.int8) if a.dtype == bool else a)
        if "particles" in self.f:
            del self.f["particles"]
        latest = self.f.create_group("particles")
        for dname in g:
            latest[dname] = g[dname]
        latest.attrs["time"] = time
        latest.attrs["step"] = step
        self.f["meta"].attrs["time"] = time
        self.f["meta"].attrs["step"] = step
        self.f.flush()             # a failed write is the snapshot's, not the next flush's
        self.snapshots.append((name, time, n))

    def _queue(self, group, values, int_keys=()):
        """Rank 0: one row of ``values`` queued for ``group`` (its datasets created on first
        use; int_keys and integer values as int64, the rest float64)."""
        if not self.root or self.error is not None:
            return
        q = self._pending.setdefault(group, {})
        for k, v in values.items():
            q.setdefault(k, []).append(v)
            if k not in self.f[group]:
                dt = np.int64 if (k in int_keys or isinstance(v, (int, np.integer))) else np.float64
                self.f[group].create_dataset(k, shape=(0,), maxshape=(None,), dtype=dt,
                                             chunks=(256,))

    def _write_pending(self):
        """Rank 0: appends the queued rows to their datasets."""
        for group, q in self._pending.items():
            g = self.f[group]
            for k, vals in q.items():
                dataset = g[k]
                n = dataset.shape[0]
                dataset.resize((n + len(vals),))
                dataset[n:] = vals
        self._pending = {}

    def append_solve(self, step, time, stats):
        """One row of /solver: the SolveStats of the pressure solve of ``step`` at time [s]."""
        self._at = (step, time)
        d = stats.as_dict()
        d.update(step=step, time=time)
        self._queue("solver", {k: d[k] for k in SOLVER_FIELDS},
                    SOLVER_INT_FIELDS)

    def append_probes(self, time, values):
        """One row of /probes: the probes' values {name: value} at time [s]."""
        self._queue("probes", {"time": time, **values})

    def append_step(self, values):
        """One row of per-step statistics; datasets are created on first use."""
        self._queue("steps", values)

    def flush(self, force=True):
        """Writes the queued rows and flushes the file: always when forced, else at most once
        per FLUSH_EVERY_S of wall time (a killed run loses at most that much history). Called
        on every rank alike; a forced flush is collective with a decomposition (a failed
        write is raised there; in serial at once)."""
        if self.root:
            now = time_mod.perf_counter()
            if force or now - self._last_flush >= FLUSH_EVERY_S:
                self._guarded(self._when("the history"), self._flush)
                self._last_flush = now
        if force or self.decomp.size == 1:
            self._sync()

    def _flush(self):
        """Rank 0: the queued rows written and the file flushed."""
        self._write_pending()
        self.f.flush()

    def close(self, status, extra_meta=None):
        """Ends the file. 'complete' (every rank; collective): FILE.partial becomes FILE, with
        the XDMF sidecar; a failed write raises WriteError and leaves FILE.partial marked
        failed. Any other status (after a failure; no messages between ranks): FILE.partial
        keeps it, as far as it can still be written."""
        if status != "complete":
            if self.root:
                self._end(status)
            return self.partial
        xdmf = os.path.splitext(self.path)[0] + ".xdmf"
        if self.root:
            end = "at the end of the run"
            self._guarded(end, self._finish, extra_meta)
            self._guarded(end, write_xdmf, self.path, self.snapshots, path=xdmf)
            self._guarded(end, self._seal)
            self._guarded(end, os.replace, self.partial, self.path)
        try:
            self._sync()
        except WriteError as e:
            if self.root:
                _remove_quietly(xdmf)          # it would point to a file that is not there
                self._mark_failed(f"failed: {e}")
            raise
        return self.path

    def _finish(self, extra_meta):
        """Rank 0: the queued rows and ``extra_meta`` (into /meta) written."""
        self._write_pending()
        m = self.f["meta"].attrs
        for k, v in (extra_meta or {}).items():
            m[k] = v if isinstance(v, (int, float, str, np.number)) else json.dumps(v)
        self.f.flush()

    def _seal(self):
        """Rank 0: /meta status 'complete', the file on disk and closed."""
        self.f["meta"].attrs["status"] = "complete"
        self.f.flush()
        self._file.fsync()         # on disk before it is renamed to the result
        f, self.f = self.f, None
        f.close()
        self._file.close()

    def _close_file(self):
        """Closes the file after a failure, quietly: the failure is being reported already."""
        f, self.f = self.f, None
        if f is not None:
            try:
                f.close()
            except Exception:      # noqa: BLE001
                pass
        if self._file is not None:
            self._file.close()

    def _end(self, status):
        """Rank 0: the status into the open file unless its writes failed (then the file is
        closed as it is), and the file closed."""
        if self.f is not None and self._file.error is None:
            try:
                self._write_pending()
                self.f["meta"].attrs["status"] = status
            except Exception:      # noqa: BLE001 - the failure is being reported already
                pass
        self._close_file()

    def _mark_failed(self, status):
        """Rank 0, after a failed end: FILE.partial marked failed if it can be written (not
        after a failed write into it: the file on disk then ends where the failure was)."""
        if self.f is not None:
            self._end(status)
            return
        if self._file is None or self._file.error is not None or not os.path.exists(self.partial):
            return
        try:
            g = GuardedFile(self.partial, create=False)
        except OSError:
            return
        try:
            with h5py.File(g, "r+") as f:
                f["meta"].attrs["status"] = status
        except Exception:          # noqa: BLE001 - a failure is being reported already
            pass
        g.close()


def write_xdmf(h5path, snapshots):
    """An XDMF sidecar (FILE.xdmf) describing the snapshots as a temporal collection of
    poly-vertex grids, so ParaView opens FILE.xdmf directly (Xdmf3 reader)."""
    base = os.path.basename(h5path)
    out = ['<?xml version="1.0" ?>', '<Xdmf Version="3.0">', '<Domain>',
           '<Grid Name="particles" GridType="Collection" CollectionType="Temporal">']
    for name, time, n in snapshots:
        g = f"{base}:/snapshots/{name}"
        out += [f'<Grid Name="step{name}" GridType="Uniform">', f'<Time Value="{time:.9g}"/>',
                f'<Topology TopologyType="Polyvertex" NumberOfElements="{n}"/>',
                '<Geometry GeometryType="XY">',
                f'<DataItem Dimensions="{n} 2" NumberType="Float" Precision="8" Format="HDF">{g}/position</DataItem>',
                '</Geometry>']
        for field, ncomp, nt, prec in (("pressure", 1, "Float", 8), ("density", 1, "Float", 8),
                                       ("velocity", 2, "Float", 8), ("kind", 1, "Char", 1),
                                       ("free_surface", 1, "Char", 1), ("gid", 1, "Int", 8),
                                       ("row_type", 1, "Char", 1)):
            at = "Vector" if ncomp == 2 else "Scalar"
            dims = f"{n} 2" if ncomp == 2 else f"{n}"
            out += [f'<Attribute Name="{field}" AttributeType="{at}" Center="Node">',
                    f'<DataItem Dimensions="{dims}" NumberType="{nt}" Precision="{prec}" '
                    f'Format="HDF">{g}/{field}</DataItem>', '</Attribute>']
        out.append('</Grid>')
    out += ['</Grid>', '</Domain>', '</Xdmf>']
    write_text_atomic(os.path.splitext(h5path)[0] + ".xdmf", "\n".join(out) + "\n")


def write_summary(path, summary, decomp=None, checkpoint=None, output=None):
    """The summary JSON at ``path``, written by rank 0 as PATH.tmp and renamed (never half a
    file: the .tmp is removed if a write fails). Collective with a decomposition: a failure
    raises WriteError on every rank, naming the complete ``output`` (or else ``checkpoint``,
    the last one kept)."""
    failed = None
    if decomp is None or decomp.rank == 0:
        try:
            write_text_atomic(path, json.dumps(summary, indent=2))
        except OSError as e:
            failed = os_error_info(e)
    failed = agree(decomp, failed)
    if failed is not None:
        note = ""
        if output is not None:
            note = (f"the output {show(output)} is complete (its /meta holds the metrics): "
                    f"{fix(failed[0])} and run again for the summary file")
        err = WriteError("summary", path, *failed, when="at the end of the run", note=note)
        err.checkpoint = checkpoint
        raise err
