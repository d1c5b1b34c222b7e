"""SPH kernels and neighbour lists against brute-force numpy."""
import numpy as np
import pytest

from isph_petsc.kernels.neighbours import nearest_mean_distance, neighbour_csr
from isph_petsc.kernels.sph import CUBIC_SPLINE, WENDLAND_C2
from reference_sph import kernel_gradients, kernel_values


@pytest.mark.parametrize("kernel", [CUBIC_SPLINE, WENDLAND_C2])
def test_kernel_normalised_and_compact(kernel):
    h = 0.7
    r = np.linspace(0, 2 * h, 20001)
    w = kernel_values(kernel, r, h)
    integral = np.trapz(2 * np.pi * r * w, r)        # int W dA over the disk of radius 2h
    assert abs(integral - 1.0) < 1e-6                 # quadrature error of the trapezoid rule
    assert kernel_values(kernel, np.array([2 * h, 2.5 * h]), h).max() == 0.0


@pytest.mark.parametrize("kernel", [CUBIC_SPLINE, WENDLAND_C2])
def test_kernel_gradient_matches_finite_difference(kernel):
    rng = np.random.default_rng(3)
    h = 0.3
    d = rng.uniform(-0.55, 0.55, size=(200, 2))
    g = kernel_gradients(kernel, d, h)
    eps = 1e-6
    for c in range(2):
        e = np.zeros(2); e[c] = eps
        fd = (kernel_values(kernel, np.linalg.norm(d + e, axis=1), h)
              - kernel_values(kernel, np.linalg.norm(d - e, axis=1), h)) / (2 * eps)
        # central differences: O(eps^2 W''') truncation, W ~ 1/h^2
        assert np.allclose(g[:, c], fd, atol=1e-6 / h ** 3, rtol=1e-6)


def brute_force(x, radius):
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)
    return [set(np.flatnonzero((d[i] < radius) & (np.arange(len(x)) != i))) for i in range(len(x))]


@pytest.mark.parametrize("n,spread", [(1, 1.0), (7, 1.0), (400, 1.0), (300, 5.0)])
def test_neighbour_lists_match_brute_force(n, spread):
    rng = np.random.default_rng(n)
    x = rng.uniform(0, spread, size=(n, 2))
    x[: n // 3] = np.round(x[: n // 3] * 10) / 10    # lattice points: exact distance ties
    radius = 0.1 * np.sqrt(spread)
    indptr, idx = neighbour_csr(x, radius)
    ref = brute_force(x, radius)
    for i in range(n):
        row = idx[indptr[i]:indptr[i + 1]]
        assert len(row) == len(set(row))
        assert set(row) == ref[i]


def test_nearest_mean_distance():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 1, size=(150, 2))
    indptr, idx = neighbour_csr(x, 0.3)
    out = np.zeros(len(x))
    nearest_mean_distance(x, indptr, idx, 6, out)
    for i in range(len(x)):
        d = np.sort(np.linalg.norm(x[idx[indptr[i]:indptr[i + 1]]] - x[i], axis=1))[:6]
        assert out[i] == pytest.approx(d.mean(), rel=1e-12)
