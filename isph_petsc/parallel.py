"""Decomposition: the particles of a run over the ranks of a communicator (collective calls).

Each rank owns the particles in one slab along the axis of the particle cloud's longer extent
([cuts[r], cuts[r + 1]) in that coordinate; a dummy belongs to its parent wall particle's rank,
so its elimination p_d = p_parent + ... never leaves the rank). The slabs are balanced by
particle count from a global histogram of the coordinate (no rank ever holds all positions)
and re-cut when the largest rank holds more than (1 + imbalance) times the mean.

A local ParticleSet is [owned particles | ghosts, grouped by source rank in the source's
order]; owned particles keep their order across rebuilds, arrivals are appended: copies of other ranks' particles within ``width`` (the widest stencil radius)
of this slab, plus the parent of every ghost dummy. ``rebuild`` migrates particles to their
new owners and rebuilds the ghosts (after positions have changed); ``update`` refreshes the
ghosts' copies of given per-particle arrays with the send lists of the last rebuild. All
transfers are buffer-based mpi4py calls on numpy arrays (Alltoall for counts, Isend/Irecv for
data); particle data is never pickled (only scalar reductions and small tables use mpi4py's
lowercase calls). A serial run is one rank of the same code: no ghosts, no messages.
"""
from dataclasses import fields

import numpy as np

from .kernels.graph import min_over_sets, scatter_min
from .particles import DUMMY, ParticleSet

HIST_BINS = 4096          # resolution of the balancing histogram (per rank count: exact enough)

_PARTICLE_ARRAYS = [f.name for f in fields(ParticleSet) if f.name not in ("n_owned", "parent")]


def mpi_comm(comm):
    """The mpi4py communicator of a petsc4py or mpi4py one."""
    return comm.tompi4py() if hasattr(comm, "tompi4py") else comm


def parent_gids(particles):
    """Each particle's parent's gid (-1 without a parent): parents that survive renumbering."""
    return np.where(particles.parent >= 0, particles.gid[np.maximum(particles.parent, 0)], -1)


def _as2d(a):
    """(n, k) view of a per-particle array (n may be 0)."""
    return a.reshape(a.shape[0], int(np.prod(a.shape[1:], dtype=np.int64)))


class Decomposition:
    """Slab decomposition (see the module docstring). ``width``: ghost layer [m]."""

    def __init__(self, comm, width, imbalance=0.10, axis=None):
        """comm: an mpi4py or petsc4py communicator, or None for a serial run (one rank)."""
        self.comm = mpi_comm(comm) if comm is not None else None
        if self.comm is not None:
            from mpi4py import MPI
            self.MPI = MPI
        self.size = self.comm.Get_size() if self.comm is not None else 1
        self.rank = self.comm.Get_rank() if self.comm is not None else 0
        self.width = float(width)
        self.imbalance = float(imbalance)
        self.axis = axis
        self.cuts = None
        self.send_idx = [np.zeros(0, np.int64) for _ in range(self.size)]
        self.recv_count = np.zeros(self.size, np.int64)
        self.rebuilds = 0
        self.recuts = 0

    # ------------------------------------------------------------------ reductions
    def allsum(self, v):
        """The sum of v over the ranks, on every rank (v itself in serial)."""
        return self.comm.allreduce(v, op=self.MPI.SUM) if self.size > 1 else v

    def bcast(self, v, root=0):
        """Rank root's v on every rank (v itself in serial)."""
        return self.comm.bcast(v, root=root) if self.size > 1 else v

    def exscan(self, n):
        """Sum of n over the lower ranks (0 on rank 0)."""
        if self.size == 1:
            return 0
        v = self.comm.exscan(n, op=self.MPI.SUM)
        return 0 if v is None else v

    def allmax(self, v):
        """The maximum of v over the ranks, on every rank (v itself in serial)."""
        return self.comm.allreduce(v, op=self.MPI.MAX) if self.size > 1 else v

    def allmin(self, v):
        """The minimum of v over the ranks, on every rank (v itself in serial)."""
        return self.comm.allreduce(v, op=self.MPI.MIN) if self.size > 1 else v

    # ------------------------------------------------------------------ ownership
    def _choose_cuts(self, coord):
        """Slab boundaries balancing the global particle count (collective)."""
        lo = self.allmin(float(coord.min()) if coord.size else np.inf)
        hi = self.allmax(float(coord.max()) if coord.size else -np.inf)
        if not np.isfinite(lo) or hi <= lo:
            hi = lo + 1.0 if np.isfinite(lo) else 1.0
            lo = lo if np.isfinite(lo) else 0.0
        edges = np.linspace(lo, hi, HIST_BINS + 1)
        hist = np.histogram(coord, bins=edges)[0].astype(np.int64)
        if self.size > 1:
            total = np.empty_like(hist)
            self.comm.Allreduce(hist, total, op=self.MPI.SUM)
            hist = total
        cumulative = np.concatenate([[0], np.cumsum(hist)])
        target = cumulative[-1] * np.arange(1, self.size) / self.size
        inner = edges[np.searchsorted(cumulative, target, side="left").clip(1, HIST_BINS)]
        self.cuts = np.concatenate([[-np.inf], inner, [np.inf]])
        self.recuts += 1

    def owner_of(self, coord):
        """Rank owning each coordinate along the decomposition axis."""
        return (np.searchsorted(self.cuts, coord, side="right") - 1).clip(0, self.size - 1)

    def _owners(self, particles, n):
        """Owners of the first n particles: by position, dummies by their parent's (a parent
        may be a ghost, e.g. a piston's foot that has just swept a bed particle: its new owner
        follows from its position by the same rule)."""
        owner = self.owner_of(particles.x[:, self.axis])
        d = np.flatnonzero(particles.kind[:n] == DUMMY)
        if d.size:
            owner[d] = owner[particles.parent[d]]
        return owner[:n]

    # ------------------------------------------------------------------ transfers
    def _exchange(self, send_lists, arrays, recv=None):
        """Sends arrays[k][send_lists[r]] to every rank r; returns, per array, what arrived,
        concatenated in source-rank order, and the per-source counts (collective). All arrays
        travel in one message per pair of ranks: each particle's entries packed as bytes.
        ``recv``: the per-source counts when known (a halo update), else exchanged first."""
        counts = np.array([len(s) for s in send_lists], np.int64)
        if recv is None:
            recv = np.empty_like(counts)
            self.comm.Alltoall(counts, recv)
        flat = [np.ascontiguousarray(_as2d(a)) for a in arrays]
        widths = [f.shape[1] * f.dtype.itemsize for f in flat]
        row = int(sum(widths))
        buf = np.empty((int(recv.sum()), row), np.uint8)
        offs = np.concatenate([[0], np.cumsum(recv)])
        reqs, packs = [], []
        for r in range(self.size):
            if r != self.rank and recv[r]:
                reqs.append(self.comm.Irecv(buf[offs[r]:offs[r + 1]], source=r, tag=77))
        for r in range(self.size):
            if r != self.rank and counts[r]:
                idx = send_lists[r]
                p = np.concatenate([f[idx].view(np.uint8).reshape(len(idx), -1) for f in flat],
                                   axis=1) if flat else np.empty((len(idx), 0), np.uint8)
                packs.append(p)
                reqs.append(self.comm.Isend(p, dest=r, tag=77))
        self.MPI.Request.Waitall(reqs)
        out, o = [], 0
        for a, f, w in zip(arrays, flat, widths):
            part = np.ascontiguousarray(buf[:, o:o + w]).view(f.dtype)
            out.append(part.reshape((-1,) + a.shape[1:]))
            o += w
        return out, recv

    # ------------------------------------------------------------------ public
    def distribute(self, particles, extras=None):
        """The local part of a particle set every rank built identically (the scene at t = 0):
        cuts chosen, owned particles kept, ghosts added. Returns (local particles, local
        extras)."""
        if self.axis is None:
            extent = particles.x.max(axis=0) - particles.x.min(axis=0)
            self.axis = int(np.argmax(extent))
        if self.size == 1:
            self.cuts = np.array([-np.inf, np.inf])
            return particles, dict(extras or {})
        # every rank holds everything here: each histograms a disjoint strided subset, so the
        # summed histogram is exactly the global one
        part = slice(self.rank, None, self.size)
        self._choose_cuts(particles.x[part, self.axis])
        owner = self._owners(particles, len(particles))
        keep = np.flatnonzero(owner == self.rank)
        local = particles.take(keep)
        local_extras = {k: np.asarray(v)[keep] for k, v in (extras or {}).items()}
        return self._with_ghosts(local, local_extras)

    def rebuild(self, particles, extras=None):
        """Migrates owned particles whose owner changed, drops the old ghosts and gathers new
        ones (collective). ``extras``: per-particle arrays carried along (e.g. the stepper's
        predicted velocity). Returns (local particles, local extras)."""
        extras = dict(extras or {})
        if self.size == 1:
            return particles, extras
        n = particles.n_owned
        loads = self.comm.allgather(n)
        if max(loads) > (1.0 + self.imbalance) * (sum(loads) / self.size):
            self._choose_cuts(particles.x[:n, self.axis])
        owner = self._owners(particles, n)
        stay = np.flatnonzero(owner == self.rank)
        leaving = [np.flatnonzero(owner == r) if r != self.rank else np.zeros(0, np.int64)
                   for r in range(self.size)]
        names = _PARTICLE_ARRAYS + ["parent_gid"] + list(extras)
        parent_gid = parent_gids(particles)
        arrays = ([getattr(particles, k) for k in _PARTICLE_ARRAYS] + [parent_gid]
                  + list(extras.values()))
        got, _ = self._exchange(leaving, [a[:n] for a in arrays])
        # the particles that stay keep their order (the spatial order the run started with,
        # which keeps ILU effective); arrivals follow, in gid order
        arrivals = np.argsort(got[names.index("gid")], kind="stable")
        merged = {k: np.concatenate([a[stay], g[arrivals]]) for k, a, g in zip(names, arrays, got)}
        local = self._from_arrays(merged, merged["gid"].shape[0])
        return self._with_ghosts(local, {k: merged[k] for k in extras})

    def update(self, *arrays):
        """Refreshes the ghost entries of per-particle arrays (owned entries are sent; each
        array is changed in place and returned). Collective."""
        if self.size == 1:
            return arrays[0] if len(arrays) == 1 else arrays
        got, _ = self._exchange(self.send_idx, [a[: self.n_owned] for a in arrays],
                                self.recv_count)
        for a, g in zip(arrays, got):
            a[self.n_owned:self.n_owned + g.shape[0]] = g
        return arrays[0] if len(arrays) == 1 else arrays

    def min_to_owners(self, a):
        """The reverse of update for a min-reduction: each ghost's entry goes back to its
        owner, which keeps the smaller of its own and the returned ones (in place;
        collective). Links seen from one side only (a row's stencil reaching a ghost that does
        not reach back) then still join the sets on both ranks."""
        if self.size == 1:
            return a
        offs = np.concatenate([[0], np.cumsum(self.recv_count)]) + self.n_owned
        back = [np.arange(offs[r], offs[r + 1]) for r in range(self.size)]
        sent = np.array([len(s) for s in self.send_idx], np.int64)
        got, _ = self._exchange(back, [a], sent)
        pos = np.concatenate([self.send_idx[r] for r in range(self.size) if r != self.rank]
                             or [np.zeros(0, np.int64)])
        scatter_min(a, pos.astype(np.int64), got[0].astype(a.dtype))
        return a

    # ------------------------------------------------------------------ internals
    def _from_arrays(self, d, n_owned):
        """A ParticleSet of the per-particle arrays d (parents given by gid in d["parent_gid"],
        found among the particles of d), the first n_owned of them owned."""
        gid = d["gid"]
        parent = np.full(gid.shape[0], -1, np.int64)
        parent_gid = d["parent_gid"]
        has = np.flatnonzero(parent_gid >= 0)
        if has.size:
            sort = np.argsort(gid)
            pos = np.searchsorted(gid[sort], parent_gid[has])
            ok = (pos < gid.size) & (gid[sort][np.minimum(pos, gid.size - 1)] == parent_gid[has])
            if not ok.all():
                raise RuntimeError("decomposition: a dummy's parent wall particle is missing on "
                                   f"rank {self.rank} (gids {parent_gid[has][~ok][:5]})")
            parent[has] = sort[pos]
        kw = {k: d[k] for k in _PARTICLE_ARRAYS}
        return ParticleSet(**kw, parent=parent, n_owned=n_owned)

    def _with_ghosts(self, local, extras):
        """Appends the ghosts of the current cuts to an owned-only local set (collective)."""
        n = len(local)
        c = local.x[:, self.axis]
        sends = []
        for r in range(self.size):
            if r == self.rank:
                sends.append(np.zeros(0, np.int64))
                continue
            near = (c >= self.cuts[r] - self.width) & (c < self.cuts[r + 1] + self.width)
            d = np.flatnonzero(near & (local.kind == DUMMY))
            near[local.parent[d]] = True            # a ghost dummy comes with its parent
            sends.append(np.flatnonzero(near))
        names = _PARTICLE_ARRAYS + ["parent_gid"] + list(extras)
        parent_gid = parent_gids(local)
        arrays = [getattr(local, k) for k in _PARTICLE_ARRAYS] + [parent_gid] + list(extras.values())
        got, recv = self._exchange(sends, arrays)
        merged = {k: np.concatenate([a, g]) for k, a, g in zip(names, arrays, got)}
        out = self._from_arrays(merged, n)
        self.send_idx, self.recv_count, self.n_owned = sends, recv, n
        self.rebuilds += 1
        return out, {k: merged[k] for k in extras}

    # ------------------------------------------------------------------ gathering
    def gather_by_gid(self, gid_owned, *arrays, root=0):
        """The owned entries of every rank on ``root``, sorted by global id (others get None).
        Ranks owning nothing take part too (no hang). Collective."""
        if self.size == 1:
            order = np.argsort(gid_owned, kind="stable")
            return tuple(np.asarray(a)[order] for a in arrays)
        counts = np.array(self.comm.allgather(len(gid_owned)), np.int64)
        out = []
        for a in (gid_owned,) + arrays:
            a2 = np.ascontiguousarray(_as2d(np.asarray(a)))
            dt = np.int64 if a2.dtype == np.bool_ else a2.dtype
            a2 = a2.astype(dt)
            w = a2.shape[1]
            buf = np.empty((int(counts.sum()), w), dt) if self.rank == root else None
            self.comm.Gatherv(a2, [buf, counts * w] if self.rank == root else None, root=root)
            if self.rank == root:
                out.append(buf.astype(np.asarray(a).dtype).reshape((-1,) + np.asarray(a).shape[1:]))
        if self.rank != root:
            return None
        order = np.argsort(out[0], kind="stable")
        return tuple(v[order] for v in out[1:])

    def gather_particles(self, particles, root=0):
        """The owned particles of every rank as one ParticleSet on ``root``, in gid order
        (others get None); on one rank, ``particles`` itself. Collective."""
        if self.size == 1:
            return particles
        n = particles.n_owned
        parent_gid = parent_gids(particles)[:n]
        arrays = [getattr(particles, k)[:n] for k in _PARTICLE_ARRAYS] + [parent_gid]
        got = self.gather_by_gid(particles.gid[:n], *arrays, root=root)
        if got is None:
            return None
        d = dict(zip(_PARTICLE_ARRAYS + ["parent_gid"], got))
        return self._from_arrays(d, d["gid"].shape[0])

    def allgather_rows(self, a):
        """Concatenation of every rank's rows of a (n_r, k) float array on all ranks (n_r may
        be 0; collective)."""
        a = np.asarray(a, np.float64)
        a = np.ascontiguousarray(a.reshape(a.shape[0], -1) if a.ndim != 2 else a)
        if self.size == 1:
            return a
        counts = np.array(self.comm.allgather(a.shape[0]), np.int64)
        buf = np.empty((int(counts.sum()), a.shape[1]))
        self.comm.Allgatherv(a, [buf, counts * a.shape[1]])
        return buf

    def connected_labels(self, local_root, gid):
        """Global connected components from local ones: local_root[i] is the representative
        (a local index) of i's component in this rank's graph over owned and ghost particles,
        in which a ghost stands for its owner's particle. Returns each local particle's
        component label, the smallest gid in its global component (collective; converges in
        about as many rounds as a component crosses slab boundaries)."""
        root = np.ascontiguousarray(local_root, np.int64)
        label = gid.astype(np.int64).copy()
        new = np.empty_like(label)
        min_over_sets(root, label, new)          # the smallest label over each local set
        label, new = new, label
        if self.size == 1:
            return label
        while True:
            self.min_to_owners(label)    # owners learn what their ghosts were joined to ...
            self.update(label)           # ... and ghosts take their owner's label
            changed = min_over_sets(root, label, new)
            label, new = new, label
            if self.allsum(changed) == 0:
                return label


def largest_component(decomp, root, gid, member, owned):
    """Mask of the local particles in the largest global connected set of ``member``
    particles, given each particle's local component representative ``root`` (a local index;
    ghosts included, standing for their owners' particles). Size counts owned members; ties go
    to the set with the smallest gid, as a serial union-find by lowest index does (collective)."""
    r = np.where(member, root, np.arange(root.size))
    label = decomp.connected_labels(r, gid)
    owned_labels = label[owned & member]
    uniq, counts = np.unique(owned_labels, return_counts=True)
    table = decomp.allgather_rows(np.stack([uniq.astype(float), counts.astype(float)], axis=1)
                                  if uniq.size else np.zeros((0, 2)))
    if table.shape[0] == 0:
        return np.zeros(root.size, bool)
    labs = table[:, 0].astype(np.int64)
    u, inv = np.unique(labs, return_inverse=True)
    size = np.bincount(inv, weights=table[:, 1])
    best = u[np.flatnonzero(size == size.max())[0]]
    return member & (label == best)
