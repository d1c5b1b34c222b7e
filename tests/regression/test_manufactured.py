"""Manufactured Poisson problem (isph_r_method.md 7, rung 3): p = sin(pi x) sin(pi y) with the
source delivered through u* = (dt/rho) grad p. Quadratic MLS makes the Rankine-source operator
consistent, so the error must fall at second order in dx (the issue asks order >= 1.8), on a
lattice and on a 20 %-jittered cloud."""
import numpy as np
import pytest

from isph_petsc import manufactured
from isph_petsc.pressure_system import Numerics


@pytest.mark.parametrize("jitter", [0.0, 0.2])
def test_second_order_convergence(petsc_solver, jitter):
    ns = np.array([20, 40, 80])
    err = np.array([manufactured.solve(n, Numerics(), petsc_solver, jitter=jitter)[0] for n in ns])
    order = np.polyfit(np.log(1.0 / ns), np.log(err), 1)[0]
    assert order >= 1.8, (err, order)
    assert err[-1] < 2e-4      # design note's prototype: 1.3e-4 (lattice), 6.2e-5 (jitter) at 80


@pytest.mark.parametrize("jitter", [0.0, 0.2])
def test_nodal_centre_is_second_order_too(petsc_solver, jitter):
    # the nodal centre term (p_i instead of the MLS value at x_i; the dam break's choice) is
    # exact for quadratics as well, so it also converges at second order, with a larger
    # constant (measured 5.1e-4 against 2.1e-5 at n = 80 on the lattice)
    ns = np.array([20, 40, 80])
    err = np.array([manufactured.solve(n, Numerics(centre="nodal"), petsc_solver, jitter=jitter)[0]
                    for n in ns])
    order = np.polyfit(np.log(1.0 / ns), np.log(err), 1)[0]
    assert order >= 1.8, (err, order)


def test_linear_mls_does_not_converge(petsc_solver):
    # the design note's key finding: linear-consistent interpolation stalls (O(1) Laplacian error)
    # in rows taken as interpolated (--row-bias raw; the corrected rows are tested below)
    ns = np.array([20, 40, 80])
    err = np.array([manufactured.solve(n, Numerics(mls="linear", row_bias="raw"),
                                       petsc_solver)[0] for n in ns])
    assert np.polyfit(np.log(1.0 / ns), np.log(err), 1)[0] < 1.0


@pytest.mark.parametrize("jitter", [0.0, 0.2])
def test_linear_rows_with_the_nodal_centre_converge_once_bias_corrected(petsc_solver, jitter):
    # linear MLS reads p(x_ik) + (m_k/4) lap p at a circle point (m_k its second moment), and the
    # nodal centre has no such term to cancel it: the raw row measures (R^2 + m)/4 lap p against
    # a source of R^2/4 of it, about 4.3 times too much at R = 0.57 dx, so the solution is O(1)
    # wrong (measured 0.39-0.42 rms on an amplitude of 1, not falling with dx). Scaled by
    # R^2 / (R^2 + m), the row is a consistent Laplacian, so the error must fall at second order
    # (the order >= 1.8), as with quadratic MLS; rows near the free surface use it.
    ns = np.array([20, 40, 80])
    raw = np.array([manufactured.solve(n, Numerics(centre="nodal", mls="linear", row_bias="raw"),
                                       petsc_solver,
                                       jitter=jitter)[0] for n in ns])
    fixed = np.array([manufactured.solve(n, Numerics(centre="nodal", mls="linear",
                                                     row_bias="corrected"),
                                         petsc_solver, jitter=jitter)[0] for n in ns])
    assert raw.min() > 0.1, raw                     # the inconsistency this option removes
    order = np.polyfit(np.log(1.0 / ns), np.log(fixed), 1)[0]
    assert order >= 1.8, (fixed, order)


def test_linear_rows_with_the_mls_centre_converge_once_bias_corrected(petsc_solver):
    # with the MLS centre the centre's own bias cancels most of the circle's (the design note's
    # 1.05 at R = 0.5 dx) but not all: raw linear rows stall (test above), corrected ones are
    # second order on a lattice, where the moments are isotropic
    ns = np.array([20, 40, 80])
    err = np.array([manufactured.solve(n, Numerics(mls="linear", row_bias="corrected"),
                                       petsc_solver)[0] for n in ns])
    order = np.polyfit(np.log(1.0 / ns), np.log(err), 1)[0]
    assert order >= 1.8, (err, order)
