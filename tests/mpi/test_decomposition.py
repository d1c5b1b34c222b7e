"""Decomposition on however many ranks pytest runs on (tests/unit/test_mpi.py launches this
file under mpirun -n 2): ownership, ghosts against a brute-force selection, halo updates,
migration and gathering. Exact comparisons: the decomposition only moves data."""
import numpy as np
import pytest

from isph_petsc.parallel import Decomposition
from isph_petsc.particles import DUMMY, FLUID, WALL, ParticleSet

MPI = pytest.importorskip("mpi4py.MPI")
COMM = MPI.COMM_WORLD
pytestmark = pytest.mark.mpi


def test_runs_on_two_ranks():
    # scripts/test.sh launches this file under mpirun -n 2: on one rank every test below would
    # pass without a message crossing ranks, so a launch that lost its second rank must fail
    assert COMM.Get_size() == 2, f"the MPI tests run on {COMM.Get_size()} rank(s), not 2"


def scene(n=40, seed=3):
    """A fluid cloud over [0, 2] x [0, 1] on a bed of wall particles, each with two dummies below."""
    rng = np.random.default_rng(seed)
    xf = rng.uniform([0, 0.1], [2, 1], size=(n * n // 4, 2))
    xw = np.stack([np.linspace(0, 2, n), np.zeros(n)], axis=1)
    xd = np.concatenate([xw - [0, 0.05], xw - [0, 0.1]])
    x = np.concatenate([xf, xw, xd])
    kind = np.concatenate([np.full(len(xf), FLUID), np.full(n, WALL), np.full(2 * n, DUMMY)])
    parent = np.full(len(x), -1)
    parent[len(xf) + n:] = len(xf) + np.tile(np.arange(n), 2)
    offset = np.zeros_like(x)
    offset[parent >= 0] = x[parent >= 0] - x[parent[parent >= 0]]
    return ParticleSet(x=x, kind=kind, vol=np.full(len(x), 0.01), gid=np.arange(len(x)),
                       parent=parent, offset=offset, p=np.arange(len(x), dtype=float))


def test_distribute_owns_each_particle_once_and_ghosts_cover_the_width():
    full = scene()
    dec = Decomposition(COMM, width=0.15)
    ps, _ = dec.distribute(full)
    owned = ps.gid[: ps.n_owned]
    every = np.concatenate(COMM.allgather(owned))
    assert np.array_equal(np.sort(every), full.gid)                   # each once
    assert np.all(np.diff(owned) > 0)          # owned keep the (here gid-ordered) input order
    lo, hi = dec.cuts[dec.rank], dec.cuts[dec.rank + 1]
    # dummies live with their parents
    d = np.flatnonzero(ps.kind[: ps.n_owned] == DUMMY)
    assert np.all(ps.parent[d] < ps.n_owned)
    assert np.array_equal(ps.x[d], ps.x[ps.parent[d]] + ps.offset[d])
    # ghosts: every non-owned particle within the width of the slab, and their parents
    c = full.x[:, 0]
    want = set(full.gid[(c >= lo - 0.15) & (c < hi + 0.15)]) - set(owned)
    got = set(ps.gid[ps.n_owned:])
    assert want <= got
    extra = got - want
    assert all(full.kind[g] == WALL for g in extra)                    # only dummies' parents
    # every local dummy's parent is local, and fields were copied exactly
    dl = np.flatnonzero(ps.kind == DUMMY)
    assert np.array_equal(ps.gid[ps.parent[dl]], full.parent[ps.gid[dl]])
    assert np.array_equal(ps.x, full.x[ps.gid]) and np.array_equal(ps.p, full.p[ps.gid])


def test_update_refreshes_ghosts_from_owners():
    dec = Decomposition(COMM, width=0.2)
    ps, _ = dec.distribute(scene())
    f = np.full(len(ps), -1.0)
    f[: ps.n_owned] = 10.0 * ps.gid[: ps.n_owned]
    k = np.zeros(len(ps), np.int8)
    k[: ps.n_owned] = (ps.gid[: ps.n_owned] % 7).astype(np.int8)
    v = np.zeros((len(ps), 2))
    v[: ps.n_owned] = ps.x[: ps.n_owned] * 3
    dec.update(f, k, v)
    assert np.array_equal(f, 10.0 * ps.gid)
    assert np.array_equal(k, (ps.gid % 7).astype(np.int8))
    assert np.array_equal(v, ps.x * 3)


def test_rebuild_migrates_and_gathers_by_gid():
    full = scene()
    moved = full.x.copy()
    moved[full.kind == FLUID, 0] = (moved[full.kind == FLUID, 0] + 0.5) % 2.0
    kind0 = full.kind.copy()
    dec = Decomposition(COMM, width=0.15)
    ps, ex = dec.distribute(full, {"tag": full.gid * 2})
    # move every fluid particle by +0.5 in x (periodic wrap to stay in [0, 2])
    fl = ps.kind == FLUID
    ps.x[fl, 0] = (ps.x[fl, 0] + 0.5) % 2.0
    ps, ex = dec.rebuild(ps, ex)
    assert np.array_equal(ex["tag"], 2 * ps.gid)
    n = ps.n_owned
    assert np.all(dec.owner_of(ps.x[:n, 0])[ps.kind[:n] != DUMMY] == dec.rank)
    g = dec.gather_by_gid(ps.gid[:n], ps.x[:n], ps.kind[:n])
    total = COMM.allreduce(n)
    assert total == len(full)
    if dec.rank == 0:
        x, kind = g
        assert np.array_equal(x, moved) and np.array_equal(kind, kind0)
    else:
        assert g is None


def line_labels(gap_at, one_sided):
    """Points on a line at spacing 0.01 with one gap after gap_at: the labels
    connected_labels gives when each rank links consecutive local particles closer than 0.015
    (only those whose left particle it owns, if one_sided), and the labels expected (the
    smallest gid of each of the two sets)."""
    x = np.arange(0.0, 2.0, 0.01)
    x = x[(x < gap_at) | (x > gap_at + 0.03)]
    n = len(x)
    full = ParticleSet(x=np.stack([x, np.zeros(n)], 1), kind=np.zeros(n), vol=np.ones(n),
                       gid=np.arange(n))
    dec = Decomposition(COMM, width=0.05)
    ps, _ = dec.distribute(full)
    order = np.argsort(ps.x[:, 0])
    root = np.arange(len(ps))           # in x order each link joins the previous set's root
    xs = ps.x[order, 0]
    for a in range(1, len(order)):
        if xs[a] - xs[a - 1] < 0.015 and (order[a - 1] < ps.n_owned or not one_sided):
            root[order[a]] = root[order[a - 1]]
    first_after_gap = int(np.flatnonzero(x > gap_at)[0])
    return dec.connected_labels(root, ps.gid), np.where(ps.gid < first_after_gap, 0,
                                                        first_after_gap)


def test_connected_labels_join_components_across_ranks():
    """Two sets (gap at x = 1.3) get the smallest gid of each as label, whatever the cuts."""
    got, want = line_labels(1.3, one_sided=False)
    assert np.array_equal(got, want)


def test_a_rank_owning_nothing_takes_part_in_gathers():
    """All particles on rank 0 (cuts forced): gathers and updates still complete everywhere."""
    full = scene(n=12)
    dec = Decomposition(COMM, width=0.1)
    ps, _ = dec.distribute(full)
    ps = dec.gather_particles(ps)
    if dec.rank == 0:
        ps.n_owned = len(ps)
    else:
        ps = full.take(np.zeros(0, np.int64))
    dec.cuts = np.array([-np.inf] + [np.inf] * dec.size)     # rank 0 owns everything
    dec.imbalance = np.inf                                   # and keeps it (no re-cut)
    ps, _ = dec.rebuild(ps)
    assert (ps.n_owned == 0) == (dec.rank > 0)
    g = dec.gather_by_gid(ps.gid[: ps.n_owned], ps.x[: ps.n_owned])
    rows = dec.allgather_rows(ps.x[: ps.n_owned])
    f = np.where(np.arange(len(ps)) < ps.n_owned, ps.gid * 1.0, -1.0)
    dec.update(f)                               # rank 0's ghosts, if any, come from nobody
    assert np.array_equal(f, ps.gid * 1.0) or dec.rank > 0
    lab = dec.connected_labels(np.zeros(len(ps), np.int64), ps.gid)     # one set per rank
    assert (lab == 0).all()
    assert rows.shape == (len(full), 2)
    if dec.rank == 0:
        assert np.array_equal(g[0], full.x)
    # with re-cutting allowed again the next rebuild balances the load (a 4096-bin histogram:
    # within a few particles of the mean here; the threshold is 10 %)
    dec.imbalance = 0.10
    ps, _ = dec.rebuild(ps)
    loads = COMM.allgather(ps.n_owned)
    assert max(loads) <= 1.1 * len(full) / dec.size and dec.recuts == 2


def test_connected_labels_with_links_seen_from_one_side():
    """A rank links a pair only when it owns the pair's left particle (like a pressure row
    whose stencil reaches a ghost that does not reach back): the sets still join across the
    ranks (gap at x = 0.7, away from the cut)."""
    got, want = line_labels(0.7, one_sided=True)
    assert np.array_equal(got, want)
