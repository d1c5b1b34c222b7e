"""Inner Rankine-source rows (seed Eq. 17): A applied to |x - x_i|^2 gives R_i^2, constants give
0, and the semi-analytical source of a linear u* is (R^2/4) div u* (isph_r_method.md 2.1-2.2)."""
import numpy as np
import pytest

from isph_petsc.kernels import rankine
from isph_petsc.kernels.mls import ORDER_LINEAR, ORDER_NONE, ORDER_SHEPARD
from isph_petsc.particles import FLUID, ParticleSet
from isph_petsc.pressure_system import Numerics, global_rows, neighbours
from reference_rows import classify_rows, rankine_radius


def rows_on_cloud(jitter, n_theta=8, equilibrate=False, seed=2, ustar=None, gamma=0.0, blend=None,
                  blend_order=ORDER_NONE, row_kind=rankine.INNER):
    dx = 0.1
    k = np.arange(12)
    I, J = np.meshgrid(k, k)
    x = np.column_stack([I.ravel(), J.ravel()]) * dx
    x += np.random.default_rng(seed).uniform(-jitter, jitter, x.shape) * dx
    m = len(x)
    ps = ParticleSet(x=x, kind=np.full(m, FLUID, np.int8), vol=np.full(m, dx * dx), gid=np.arange(m))
    num = Numerics(n_theta=n_theta)
    nbr = neighbours(ps, num, dx)
    R = rankine_radius(ps, nbr, num, dx)
    rt = np.full(m, row_kind, np.int8)
    row_of = global_rows(rt, m)
    z = np.zeros(m)
    u = np.zeros((m, 2)) if ustar is None else ustar(x)
    out = rankine.assemble_rows(m, x, ps.vol, rt, row_of, ps.parent, z, z, R, np.zeros((m, 2)), z,
                                u, np.full(m, 1000.0), nbr[0], nbr[1], num.h(dx), 0, 2, n_theta,
                                gamma, 1.0 - gamma, 1000.0, 1.0, dx, equilibrate, False, rt.copy(),
                                np.zeros(m, bool), False, np.ones(m) if blend is None else blend,
                                blend_order)
    # rows whose whole stencil lies inside the cloud
    inner = np.flatnonzero(np.all((x > 3.5 * dx) & (x < 7.5 * dx), axis=1))
    return x, R, out, inner


@pytest.mark.parametrize("jitter", [0.0, 0.2])
@pytest.mark.parametrize("n_theta", [4, 8, 16])
def test_row_applied_to_r_squared_gives_R_squared(jitter, n_theta):
    x, R, (indptr, cols, vals, *_), inner = rows_on_cloud(jitter, n_theta)
    assert inner.size > 10
    for i in inner:
        c, v = cols[indptr[i]:indptr[i + 1]], vals[indptr[i]:indptr[i + 1]]
        p = np.sum((x[c] - x[i]) ** 2, axis=1)
        assert v @ p == pytest.approx(R[i] ** 2, rel=1e-10)
        assert abs(v.sum()) < 1e-12 * np.abs(v).sum()          # constants are in the null space


def test_equilibrated_rows_have_positive_order_one_diagonal():
    x, R, (indptr, cols, vals, *_), inner = rows_on_cloud(0.0, equilibrate=True)
    for i in inner:
        c, v = cols[indptr[i]:indptr[i + 1]], vals[indptr[i]:indptr[i + 1]]
        d = v[c == i][0]
        assert 1.0 < d < 10.0


@pytest.mark.parametrize("jitter", [0.0, 0.2])
def test_source_of_linear_velocity_is_scaled_divergence(jitter):
    G = np.array([[0.3, -1.1], [0.7, 0.5]])           # div u* = 0.8
    rho, dt = 1000.0, 1.0
    x, R, out, inner = rows_on_cloud(jitter, ustar=lambda x: (x - 0.3) @ G.T)
    rhs = out[3]
    for i in inner:
        assert rhs[i] == pytest.approx(rho / dt * R[i] ** 2 / 4 * np.trace(G), rel=1e-10)


def test_density_term_of_source():
    x, R, out, inner = rows_on_cloud(0.0, gamma=0.3)
    # rho* = rho0 here, so the density term vanishes and the zero velocity gives no source
    assert np.abs(out[3][inner]).max() == 0.0


def test_fused_classification_matches_reference():
    """The numba one-pass classify_and_radius equals the plain numpy definitions."""
    from isph_petsc.geometry import assemble_scene_particles, fluid_block, rectangular_tank
    from isph_petsc.pressure_system import R_CAP, R_FLOOR
    dx = 0.05
    fl, top = fluid_block(dx, dx, 19, 6, dx, 1000.0, jitter=0.2, keep_top_row_height=True)
    fl.free_surface[:] = top
    ps = assemble_scene_particles([fl, rectangular_tank(1.0, 0.5, dx)])   # walls above the water: dry
    num = Numerics()
    nbr = neighbours(ps, num, dx)
    for waterline in (False, True):
        rt, R = np.empty(len(ps), np.int8), np.empty(len(ps))
        rankine.classify_and_radius(ps.x, ps.kind, ps.free_surface, nbr[0], nbr[1], num.h(dx),
                                    num.r_factor, R_FLOOR * dx, num.r_factor * R_CAP * dx, 3,
                                    waterline, rt, R)
        assert np.array_equal(rt, classify_rows(ps, nbr, num.h(dx), waterline))
        assert np.allclose(R, rankine_radius(ps, nbr, num, dx), rtol=1e-14, atol=0)
        assert np.any(rt == rankine.DIRICHLET) and np.any(rt[ps.kind == 1] == rankine.DIRICHLET)
        if waterline:     # the side-wall particles level with the top (surface) row are in air
            side = (ps.kind == 1) & (np.abs(ps.x[:, 1] - 6 * dx) < 1e-9)
            assert np.all(rt[side] == rankine.DIRICHLET)
        else:
            no_wl = rt.copy()
    assert np.count_nonzero(rt != no_wl) > 0


@pytest.mark.parametrize("jitter", [0.0, 0.2])
def test_rankine_divergence_is_exact_for_linear_velocities(jitter):
    """The projection check's D (rankine.rankine_divergence): the inner rows' source operator,
    4/R^2 R/(2N) sum_k u(x_ik) . e_k, is exact for a linear u with quadratic (and linear) MLS,
    which reproduces it at every circle point, and N >= 3 symmetric points: D u = du/dx + dv/dy
    to rounding at every inner row, on a lattice and on a 20 %-jittered cloud."""
    from isph_petsc import manufactured
    from isph_petsc.kernels.mls import MLS_ORDERS
    from isph_petsc.kernels.sph import KERNEL_IDS
    from isph_petsc.pressure_system import Numerics, classify, neighbours
    numerics = Numerics(centre="nodal", n_theta=4)
    particles, interior = manufactured.build(20, jitter, seed=3)
    dx = 1.0 / 20
    nbr = neighbours(particles, numerics, dx)
    row_type, radius = classify(particles, nbr, numerics, dx)
    x = particles.x
    u = np.column_stack([0.3 * x[:, 0] - 1.1 * x[:, 1] + 2.0, 0.7 * x[:, 0] + 0.5 * x[:, 1]])
    zero = np.zeros_like(u)
    d, d0 = np.zeros(len(x)), np.zeros(len(x))
    for mls in ("quadratic", "linear"):
        rankine.rankine_divergence(len(x), x, particles.vol, row_type, radius, u, zero, nbr[0],
                                   nbr[1], numerics.h(dx), KERNEL_IDS["cubic"], MLS_ORDERS[mls],
                                   4, np.zeros(len(x), bool), d, d0)
        inner = row_type == rankine.INNER
        assert inner.sum() > 200
        assert np.abs(d[inner] - 0.8).max() < 1e-9
        assert np.abs(d0[inner]).max() == 0.0


def test_rankine_divergence_is_the_assembled_source():
    """The projection check's D is the operator the pressure equation uses: on the manufactured
    problem's jittered cloud with a non-linear u*, gamma = 0 and no equilibration, the inner rows'
    right-hand side is rho0/dt R_i^2/4 D u*_i (the Dirichlet columns carry p = 0), to rounding."""
    from isph_petsc import manufactured
    from isph_petsc.kernels.mls import MLS_ORDERS
    from isph_petsc.kernels.sph import KERNEL_IDS
    from isph_petsc.pressure_system import assemble_pressure_system
    numerics = Numerics(centre="nodal", n_theta=4, equilibrate=False)
    particles, _ = manufactured.build(16, 0.2, seed=4)
    dx, rho0, dt = 1.0 / 16, 1000.0, 1e-3
    nbr = neighbours(particles, numerics, dx)
    x = particles.x
    u = np.column_stack([np.sin(3 * x[:, 0]) * x[:, 1], np.cos(2 * x[:, 1]) + x[:, 0] ** 2])
    system = assemble_pressure_system(particles, nbr, numerics, dx, rho0, u, np.zeros_like(u),
                                      np.full(len(x), rho0), dt, gamma=0.0)
    d, other = np.zeros(len(x)), np.zeros(len(x))
    rankine.rankine_divergence(len(x), x, particles.vol, system.row_type, system.R, u, u,
                               nbr[0], nbr[1], numerics.h(dx), KERNEL_IDS["cubic"],
                               MLS_ORDERS[numerics.mls], numerics.n_theta,
                               np.zeros(len(x), bool), d, other)
    rows = system.row_particle
    inner = system.row_type[rows] == rankine.INNER
    assert inner.sum() > 100
    expected = rho0 / dt * system.R[rows] ** 2 / 4 * d[rows]
    assert np.allclose(system.rhs[inner], expected[inner], rtol=1e-10, atol=0.0)


@pytest.mark.parametrize("interp", [False, True])
def test_blended_row_is_the_weighted_sum_of_the_inner_row_and_its_target(interp):
    # --sheet-rows blended: a row of weight w is w (equilibrated inner row) + (1 - w) p_i = 0;
    # blended-interp: + (1 - w) (p_i - sum_j S_j p_j), the interpolation row; right-hand side
    # w b. w = 1 leaves the row bit for bit, w = 0 is the target's row itself
    ustar = lambda x: np.column_stack([np.sin(3 * x[:, 0]), x[:, 1] ** 2])   # noqa: E731
    x, R, (ip, cols, vals, rhs, rowp, *_), inner = rows_on_cloud(0.1, equilibrate=True,
                                                                 ustar=ustar, gamma=0.1)
    _, _, (ipi, colsi, valsi, *_), _ = rows_on_cloud(0.1, equilibrate=True,
                                                     row_kind=rankine.INTERP)
    blend = np.ones(len(x))
    i, k = inner[0], inner[1]
    blend[i], blend[k] = 0.0, 0.3
    _, _, (ip2, cols2, vals2, rhs2, *_), _ = rows_on_cloud(0.1, equilibrate=True, ustar=ustar,
                                                           gamma=0.1, blend=blend,
                                                           blend_order=ORDER_SHEPARD if interp
                                                           else ORDER_NONE)

    def dense(ip, cols, vals, r):
        row = np.zeros(len(x))
        np.add.at(row, cols[ip[r]:ip[r + 1]], vals[ip[r]:ip[r + 1]])
        return row

    for r in range(len(rhs)):
        w = blend[rowp[r]]
        row, row2 = dense(ip, cols, vals, r), dense(ip2, cols2, vals2, r)
        if w == 1.0:
            assert np.array_equal(row, row2) and rhs[r] == rhs2[r]
        else:
            target = np.zeros(len(x))
            if interp:
                target = dense(ipi, colsi, valsi, r)
                assert target[rowp[r]] == 1.0 and np.isclose(target.sum(), 0.0, atol=1e-12)
            else:
                target[rowp[r]] = 1.0
            assert np.allclose(row2, w * row + (1.0 - w) * target, rtol=1e-12, atol=1e-12)
            assert np.isclose(rhs2[r], w * rhs[r], rtol=1e-12, atol=0.0)


def test_sheet_weights_leave_the_bulk_and_the_layer_below_the_surface_as_they_are():
    # Marrone's lambda: about 0.5 on a flat surface, 0.9 one layer below, 1 inside (measured
    # here with the cubic kernel, h = 1.3 dx), so only rows whose support is mostly empty blend
    from isph_petsc.pressure_system import sheet_weights
    dx = 0.1
    I, J = np.meshgrid(np.arange(20), np.arange(8))
    x = np.column_stack([I.ravel(), J.ravel()]) * dx
    x = np.vstack([x, [[1.0, 1.6], [1.05, 1.6]]])     # a pair of spray particles above it
    m = len(x)
    ps = ParticleSet(x=x, kind=np.full(m, FLUID, np.int8), vol=np.full(m, dx * dx),
                     gid=np.arange(m))
    num = Numerics(sheet_rows="blended")
    nbr = neighbours(ps, num, dx)
    rt = np.full(m, rankine.INNER, np.int8)
    w = sheet_weights(ps, nbr, num, dx, rt)
    below = (np.abs(x[:, 1] - 0.6) < 1e-9) & (x[:, 0] > 0.4) & (x[:, 0] < 1.5)
    bulk = (x[:, 1] > 0.15) & (x[:, 1] < 0.55) & (x[:, 0] > 0.4) & (x[:, 0] < 1.5)
    assert np.all(w[below | bulk] == 1.0)
    assert np.all(w[-2:] == 0.0)            # two particles alone: lambda far below 0.2
    assert np.all(sheet_weights(ps, nbr, Numerics(), dx, rt) == 1.0)


def test_blended_row_with_the_linear_target_keeps_a_linear_pressure():
    # blended-interp-linear: the target p_i - sum_j F_j(x_i) p_j with linear MLS weights is
    # exact for a linear p (hydrostatics), as the inner row is, so the blended row applied to
    # a linear p gives 0 to rounding; the p = 0 target does not (it pulls p_i to 0)
    blend = np.ones(144)
    x, R, (ip, cols, vals, rhs, rowp, *_), inner = rows_on_cloud(0.2, equilibrate=True)
    blend[inner[:6]] = np.linspace(0.0, 0.9, 6)
    p = 3.0 + 2.0 * x[:, 0] - 5.0 * x[:, 1]
    for linear in (True, False):
        _, _, (ip2, cols2, vals2, *_), _ = rows_on_cloud(
            0.2, equilibrate=True, blend=blend, blend_order=ORDER_LINEAR if linear else ORDER_NONE)
        applied = np.array([vals2[ip2[r]:ip2[r + 1]] @ p[cols2[ip2[r]:ip2[r + 1]]]
                            for r in range(len(rowp))])
        blended = np.isin(rowp, inner[:6])
        if linear:
            assert np.abs(applied[blended]).max() < 1e-10 * np.abs(p).max()
        else:
            assert np.allclose(applied[blended], (1.0 - blend[rowp[blended]]) * p[rowp[blended]],
                               atol=1e-10)
