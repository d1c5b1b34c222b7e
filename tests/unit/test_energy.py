"""The energy budget's formulas (isph_petsc.energy) on hand-made steps whose every term is known
in closed form: kinetic and potential energy, the viscous and pressure works from the
velocities, the frame's and the walls' work, the corrections' changes, the removed energy, and
the closure of the row (the columns add up to E^{n+1} - E^n)."""
from types import SimpleNamespace

import numpy as np
import pytest

from isph_petsc.energy import COLUMNS, StepBudget, energy_scale, energy_summary
from isph_petsc.parallel import Decomposition
from isph_petsc.particles import FLUID, WALL, ParticleSet

RHO0, DX, DT = 1000.0, 0.1, 0.01
G = np.array([0.0, -9.81])


def particles():
    """Two fluid particles and a wall particle (normal out of the fluid, -x: a left wall)."""
    x = np.array([[0.5, 0.2], [0.6, 0.4], [0.0, 0.2]])
    return ParticleSet(x=x, kind=np.array([FLUID, FLUID, WALL], np.int8),
                       vol=np.full(3, DX * DX), gid=np.arange(3),
                       u=np.array([[1.0, 0.0], [0.0, -2.0], [0.0, 0.0]]),
                       normal=np.array([[0.0, 0.0], [0.0, 0.0], [-1.0, 0.0]]))


def make_step(ps, frame=None):
    stepper = SimpleNamespace(g=G)
    return SimpleNamespace(particles=ps, stepper=stepper, scene=SimpleNamespace(rho0=RHO0),
                           state=SimpleNamespace(fluid=ps.kind == FLUID), frame_acc=frame,
                           arrays={}, dt=DT, decomp=Decomposition(None, 0.0))


def stage(name):
    return SimpleNamespace(name=name)


def energy(ps):
    m = RHO0 * DX * DX
    f = ps.kind == FLUID
    return (0.5 * m * (ps.u[f] ** 2).sum(), m * 9.81 * ps.x[f, 1].sum())


@pytest.mark.parametrize("frame", [None, np.array([0.5, 0.0])])
def test_works_and_closure(frame):
    ps = particles()
    step = make_step(ps, frame)
    k0, p0 = energy(ps)
    budget = StepBudget(step)
    m = RHO0 * DX * DX
    body = G + (frame if frame is not None else 0.0)
    u_n = ps.u.copy()
    visc = np.array([[0.1, 0.2], [-0.3, 0.0], [0.0, 0.0]])       # nu lap u [m/s^2]
    ustar = u_n + DT * (body + visc)
    grad_over_rho = np.array([[2.0, 1.0], [0.0, -4.0], [0.0, 0.0]])
    u_new = ustar - DT * grad_over_rho
    step.arrays.update(u_n=u_n, x_n=ps.x.copy(), ustar=ustar,
                       wall_vel=np.array([[0.0, 0.0], [0.0, 0.0], [0.3, 0.0]]))
    ps.u[:2] = u_new[:2]
    ps.x[:2] += 0.5 * DT * (u_n[:2] + u_new[:2])
    ps.p[2] = 500.0
    budget.after(stage("correct"), step)
    e_correct = sum(energy(ps))
    ps.x[0, 1] += 0.01                                            # a shift, up by 1 cm
    budget.after(stage("shift"), step)
    row = budget.finish(step)
    assert set(row) == set(COLUMNS)
    mid = 0.5 * (u_n[:2] + u_new[:2])
    assert row["de_viscosity"] == pytest.approx(m * DT * np.sum(mid * visc[:2]), rel=1e-12)
    assert row["de_pressure"] == pytest.approx(-m * DT * np.sum(mid * grad_over_rho[:2]),
                                               rel=1e-12)
    # the left wall moving at +0.3 m/s into the fluid against 500 Pa over ds = dx: work in
    assert row["w_walls"] == pytest.approx(DT * 500.0 * 0.3 * DX, rel=1e-12)
    expected_frame = m * DT * np.sum(mid @ frame) if frame is not None else 0.0
    assert row["w_frame"] == pytest.approx(expected_frame, rel=1e-12, abs=1e-15)
    # gravity's exchange of K and P is exact: the works are the whole change up to correct
    assert e_correct - (k0 + p0) == pytest.approx(
        row["de_viscosity"] + row["de_pressure"] + row["w_frame"], rel=1e-10)
    assert row["de_shift"] == pytest.approx(m * 9.81 * 0.01, rel=1e-9)
    assert row["de_projection"] == pytest.approx(
        0.5 * m * ((u_new[:2] ** 2).sum() - (ustar[:2] ** 2).sum()), rel=1e-12)
    k1, p1 = energy(ps)
    assert (row["e_kinetic"], row["e_potential"]) == (pytest.approx(k1), pytest.approx(p1))
    assert row["de_total"] == pytest.approx(k1 + p1 - k0 - p0, rel=1e-12)


def test_removed_energy():
    ps = particles()
    step = make_step(ps)
    budget = StepBudget(step)
    step.arrays.update(u_n=ps.u.copy(), x_n=ps.x.copy(), ustar=ps.u.copy())
    budget.after(stage("correct"), step)
    gone = sum(e for e in (0.5 * RHO0 * DX * DX * 1.0, RHO0 * DX * DX * 9.81 * 0.2))
    step.particles = ps.take(np.array([1, 2]))        # particle 0 (u = 1 m/s, y = 0.2 m) removed
    step.state.fluid = step.particles.kind == FLUID   # as the stepper's masks follow it
    budget.after(stage("remove_lost"), step)
    row = budget.finish(step)
    assert row["e_removed"] == pytest.approx(gone, rel=1e-12)
    assert row["de_total"] == pytest.approx(-gone, rel=1e-12)


def test_summary_created_energy_counts_work_and_removal():
    """created = E - E0 + E_removed - W: a run whose energy rises by exactly the walls' work
    and falls by exactly what was removed created nothing."""
    rows = []
    e = 10.0
    for i, (work, removed) in enumerate([(1.0, 0.0), (0.5, 2.0), (0.0, 0.0)]):
        de = work - removed
        rows.append({**dict.fromkeys(COLUMNS, 0.0), "time": 0.1 * (i + 1), "w_walls": work,
                     "e_removed": removed, "de_total": de, "e_kinetic": e + de, "e_potential": 0.0})
        e += de
    s = energy_summary(rows, 4.0, "test")
    assert s["E0"] == pytest.approx(10.0)
    assert s["created_max"] == pytest.approx(0.0, abs=1e-12)
    assert s["work"] == pytest.approx(1.5) and s["removed"] == pytest.approx(2.0)
    rows[1]["de_pressure"] = 0.9          # 0.4 beyond the walls' 0.5 in one step
    assert energy_summary(rows, 4.0)["pressure_gain_steps"] == 1


def test_scale_is_the_layer_energy_without_a_releasable_one():
    """rho g A d / 2 for a layer of depth d (particle centres from 0 to d)."""
    y = np.repeat(np.arange(11) * 0.1, 5)
    x = np.tile(np.arange(5) * 0.1, 11)
    ps = ParticleSet(x=np.column_stack([x, y]), kind=np.zeros(55, np.int8), vol=np.full(55, 0.01),
                     gid=np.arange(55))
    scene = SimpleNamespace(particles=ps, info={}, gravity=(0.0, -9.81), rho0=RHO0)
    scale, _ = energy_scale(scene)
    assert scale == pytest.approx(RHO0 * 9.81 * 0.01 * y.sum())
    scene.info["releasable_energy"] = 7.0
    assert energy_scale(scene)[0] == 7.0
