"""MLS weights reproduce polynomials of their order (round-off tolerance), and fall back."""
import math

import numpy as np
import pytest

from isph_petsc.kernels.mls import (ORDER_LINEAR, ORDER_QUADRATIC, ORDER_SHEPARD, mls_point,
                                    mls_weights, prepare_candidates)
from isph_petsc.kernels.sph import CUBIC_SPLINE, WENDLAND_C2


def cloud(jitter, seed=0, n=9, dx=0.1):
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    x = np.column_stack([i.ravel(), j.ravel()]) * dx
    x += np.random.default_rng(seed).uniform(-jitter, jitter, x.shape) * dx
    return x, np.full(len(x), dx * dx), dx


def quad(x):
    return 1.3 - 0.7 * x[:, 0] + 2.1 * x[:, 1] + 3.0 * x[:, 0] ** 2 - 1.7 * x[:, 0] * x[:, 1] + 0.4 * x[:, 1] ** 2


def work():
    return np.empty((6, 6)), np.empty(6), np.empty(6)


@pytest.mark.parametrize("jitter", [0.0, 0.2])
@pytest.mark.parametrize("kernel", [CUBIC_SPLINE, WENDLAND_C2])
def test_quadratic_mls_reproduces_quadratics(jitter, kernel):
    x, vol, dx = cloud(jitter)
    h = 1.3 * dx
    cand = np.arange(len(x))
    F = np.empty(len(x))
    M, a, q = work()
    rng = np.random.default_rng(5)
    for p in rng.uniform(0.3, 0.5, size=(25, 2)):
        used = mls_weights(p[0], p[1], cand, len(cand), x, vol, h, kernel, ORDER_QUADRATIC, F, M, a, q)
        assert used == ORDER_QUADRATIC
        val = F @ quad(x)
        assert val == pytest.approx(quad(p[None])[0], abs=1e-11)   # O(1) values: round-off of a 6x6 solve


@pytest.mark.parametrize("jitter", [0.0, 0.2])
def test_linear_mls_reproduces_linear_but_not_quadratic(jitter):
    x, vol, dx = cloud(jitter)
    h = 1.3 * dx
    cand = np.arange(len(x))
    F = np.empty(len(x))
    M, a, q = work()
    p = np.array([0.43, 0.37])
    used = mls_weights(p[0], p[1], cand, len(cand), x, vol, h, CUBIC_SPLINE, ORDER_LINEAR, F, M, a, q)
    assert used == ORDER_LINEAR
    lin = 0.3 + 2 * x[:, 0] - x[:, 1]
    assert F @ lin == pytest.approx(0.3 + 2 * p[0] - p[1], abs=1e-12)
    assert abs(F @ (x[:, 0] ** 2) - p[0] ** 2) > 1e-6


def test_fast_path_matches_general_mls():
    x, vol, dx = cloud(0.2, seed=3)
    h = 1.3 * dx
    cand = np.arange(len(x))
    nc = len(cand)
    c = x[40]
    rel, qc, Qc = np.empty((nc, 2)), np.empty((nc, 6)), np.empty((nc, 21))
    prepare_candidates(c[0], c[1], cand, nc, x, h, rel, qc, Qc)
    F1, F2 = np.empty(nc), np.empty(nc)
    M, a, q = work()
    Mp = np.empty(21)
    for k in range(8):
        e = 0.05 * np.array([math.cos(k), math.sin(k)])
        u1 = mls_weights(c[0] + e[0], c[1] + e[1], cand, nc, x, vol, h, CUBIC_SPLINE, 2, F1, M, a, q)
        u2 = mls_point(e[0], e[1], cand, nc, rel, qc, Qc, vol, h, CUBIC_SPLINE, 2, F2, M, a, Mp)
        assert u1 == u2 == ORDER_QUADRATIC
        assert np.allclose(F1, F2, atol=1e-12)


def test_sparse_neighbourhood_falls_back():
    vol = np.full(5, 0.01)
    h = 0.13
    M, a, q = work()
    F = np.empty(5)
    # 5 nodes: too few for a quadratic fit (needs 8) -> linear
    x = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.1], [-0.1, 0.0], [0.0, -0.1]])
    assert mls_weights(0.01, 0.02, np.arange(5), 5, x, vol, h, 0, 2, F, M, a, q) == ORDER_LINEAR
    # 2 nodes: Shepard, weights sum to one
    x2 = np.array([[0.0, 0.0], [0.1, 0.0]])
    assert mls_weights(0.02, 0.0, np.arange(2), 2, x2, vol, h, 0, 2, F, M, a, q) == ORDER_SHEPARD
    assert F[:2].sum() == pytest.approx(1.0)
    # collinear nodes: the quadratic moment matrix is singular -> linear also fails -> Shepard
    x3 = np.column_stack([np.linspace(-0.1, 0.1, 5), np.zeros(5)])
    assert mls_weights(0.0, 0.0, np.arange(5), 5, x3, vol, h, 0, 1, F, M, a, q) == ORDER_SHEPARD
