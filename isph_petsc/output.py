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
    Snapshots are in gid order on any number of ranks: one layout."""

    def __init__(self, path, meta, probe_names=(), decomp=None):
        from .parallel import Decomposition
        self.decomp = decomp or Decomposition(None, 0.0)     # serial: gid order, no messages
        self.root = self.decomp.rank == 0
        self.path = os.path.abspath(path)
        self.partial = self.path + ".partial"
        self.snapshots = []
        if not self.root:
            return
        os.makedirs(os.path.dirname(self.path), exist_ok=True)
        # a stale result of an earlier run must not survive next to this run's (partial) output
        for stale in (self.path, os.path.splitext(self.path)[0] + ".xdmf"):
            if os.path.exists(stale):
                os.remove(stale)
        self.f = h5py.File(self.partial, "w")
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

    def write_snapshot(self, step, time, ps, extra=None):
        """The owned particles' fields (and ``extra`` per-particle arrays), in gid order.
        Collective with a decomposition."""
        n = ps.n_owned
        data = {d: getattr(ps, a)[:n] for d, a in SNAPSHOT_FIELDS.items()}
        data.update({d: np.asarray(a)[:n] for d, a in (extra or {}).items()})
        got = self.decomp.gather_by_gid(ps.gid[:n], *data.values())
        if not self.root:
            return
        data = dict(zip(data, got))
        n = data["gid"].shape[0]
        name = f"{step:06d}"
        g = self.f["snapshots"].create_group(name)
        g.attrs["time"] = time
        g.attrs["step"] = step
        for dname, a in data.items():
            g.create_dataset(dname, data=a.astype(np.int8) if a.dtype == bool else a)
        if "particles" in self.f:
            del self.f["particles"]
        pg = self.f.create_group("particles")
        for dname in g:
            pg[dname] = g[dname]
        pg.attrs["time"] = time
        pg.attrs["step"] = step
        self.snapshots.append((name, time, n))
        self.f["meta"].attrs["time"] = time
        self.f["meta"].attrs["step"] = step

    def _queue(self, group, values, int_keys=()):
        if not self.root:
            return
        q = self._pending.setdefault(group, {})
        for k, v in values.items():
            q.setdefault(k, []).append(v)
            if k not in self.f[group]:
                dt = np.int64 if (k in int_keys or isinstance(v, (int, np.integer))) else np.float64
                self.f[group].create_dataset(k, shape=(0,), maxshape=(None,), dtype=dt,
                                             chunks=(256,))

    def _write_pending(self):
        for group, q in self._pending.items():
            g = self.f[group]
            for k, vals in q.items():
                ds = g[k]
                n = ds.shape[0]
                ds.resize((n + len(vals),))
                ds[n:] = vals
        self._pending = {}

    def append_solve(self, step, time, stats):
        d = stats.as_dict()
        d.update(step=step, time=time)
        self._queue("solver", {k: d[k] for k in SOLVER_FIELDS},
                    SOLVER_INT_FIELDS)

    def append_probes(self, time, values):
        self._queue("probes", {"time": time, **values})

    def append_step(self, values):
        """One row of per-step statistics; datasets are created on first use."""
        self._queue("steps", values)

    def flush(self, force=True):
        """Writes the queued rows and flushes the file: always when forced, else at most once
        per FLUSH_EVERY_S of wall time (a killed run loses at most that much history)."""
        if not self.root:
            return
        now = time_mod.perf_counter()
        if force or now - self._last_flush >= FLUSH_EVERY_S:
            self._write_pending()
            self.f.flush()
            self._last_flush = now

    def close(self, status, extra_meta=None):
        if not self.root:
            return self.path if status == "complete" else self.partial
        self._write_pending()
        m = self.f["meta"].attrs
        for k, v in (extra_meta or {}).items():
            m[k] = v if isinstance(v, (int, float, str, np.number)) else json.dumps(v)
        m["status"] = status
        self.f.close()
        if status == "complete":
            os.replace(self.partial, self.path)
            write_xdmf(self.path, self.snapshots)
        return self.path if status == "complete" else self.partial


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
    tmp = os.path.splitext(h5path)[0] + ".xdmf.tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(out) + "\n")
    os.replace(tmp, os.path.splitext(h5path)[0] + ".xdmf")
