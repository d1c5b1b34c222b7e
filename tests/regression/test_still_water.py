"""Still water (seed Sec. 5) through the command line, as a user runs it.

With quadratic (or linear) MLS, the wall rows, dummy elimination and Dirichlet top row are all
exact for a linear pressure, so the discrete solution is hydrostatic up to the solver tolerance
(isph_r_method.md 3 and 7): with rtol 1e-10 and O(1) equilibrated rows the error must be far
below 1e-5 rho g h, on a lattice and on a 20 %-jittered cloud.
"""
import json

import h5py
import numpy as np
import pytest

from conftest import run_cli
from isph_petsc.kernels.sph import kernel_value


def run_still_water(tmp_path, *args, name="sw"):
    out, summ = tmp_path / f"{name}.h5", tmp_path / f"{name}.json"
    p = run_cli(["run", "still_water", "--output", str(out), "--summary", str(summ), "--quiet", *args])
    assert p.returncode == 0, p.stderr
    return json.loads(summ.read_text()), out


@pytest.mark.parametrize("jitter", ["0", "0.2"])
def test_hydrostatic_to_solver_tolerance(tmp_path, jitter):
    s, _ = run_still_water(tmp_path, "--ny", "50", "--jitter", jitter, "-ksp_rtol", "1e-10")
    assert s["solver"]["all_converged"]
    assert s["metrics"]["p_error_max_rel"] < 1e-5
    assert s["mls_evaluations"]["quadratic"] > 0 and s["mls_evaluations"]["no_nodes"] == 0


def test_seed_probe_at_least_as_good_as_seed_best(tmp_path):
    # seed Table 4, Ny = 50: best (GMRES) 0.49012 against 0.49000, i.e. 2.4e-4 relative
    s, _ = run_still_water(tmp_path, "--ny", "50", "-ksp_type", "gmres", "-pc_type", "ilu")
    m = s["metrics"]
    assert m["p_probe_exact_over_rho_g"] == pytest.approx(0.49, abs=1e-12)
    assert abs(m["p_probe_over_rho_g"] - 0.49) / 0.49 <= 2.4e-4
    assert s["solver"]["iterations_max"] <= 32          # the seed's GMRES + ILU(0) count


@pytest.mark.parametrize("ksp", ["cgs", "bcgs", "gmres"])
@pytest.mark.parametrize("pc", ["none", "jacobi", "ilu"])
def test_all_seed_solver_combinations_converge(tmp_path, ksp, pc):
    s, _ = run_still_water(tmp_path, "--ny", "50", "-ksp_type", ksp, "-pc_type", pc, name=ksp + pc)
    sol = s["solver"]
    assert (sol["ksp_type"], sol["pc_type"]) == (ksp, pc)
    # converged by the Krylov method itself: a solve the direct-LU fallback rescued (on by
    # default) counts as a failure here, not as a pass
    assert sol["all_converged"] and sol["krylov_failures"] == 0, sol
    assert sol["direct_fallbacks"] == 0 and not any(r.startswith("DIRECT_LU") for r in sol["reasons"])
    # the discretisation is exact for hydrostatics, so only the solver tolerance (rtol 1e-6)
    # remains: every combination must beat the seed's best probe deviation, 2.4e-4 (Table 4,
    # GMRES), everywhere in the fluid, not only at the probe
    assert s["metrics"]["p_error_max_rel"] < 2.4e-4


@pytest.mark.parametrize("estimator", ["continuity", "summation"])
def test_output_layout(tmp_path, estimator):
    s, out = run_still_water(tmp_path, "--ny", "20", "--density-estimator", estimator,
                             name=estimator)
    with h5py.File(out, "r") as f:
        assert f["meta"].attrs["status"] == "complete"
        assert json.loads(f["meta"].attrs["parameters"])["ny"] == 20
        P = f["particles"]
        n = P["position"].shape[0]
        assert n == s["n_fluid"] + s["n_wall"] + s["n_dummy"]
        for k in ("velocity", "pressure", "kind", "free_surface", "gid", "density", "row_type"):
            assert P[k].shape[0] == n
        assert sorted(P["gid"][...]) == list(range(n))
        kind, fs, y = P["kind"][...], P["free_surface"][...], P["position"][:, 1]
        assert np.all(fs[kind == 0] == (np.isclose(y[kind == 0], 0.5)))
        assert f["solver/iterations"].shape == (1,) and f["solver/reason"][0] > 0
        rho, x, dx = P["density"][...], P["position"][...], 0.5 / 20
        if estimator == "continuity":
            # the default: the density each particle carries. Walls and dummies carry rho0; the
            # fluid's changes by exp(-dt div u) with u the solver-tolerance residual of still
            # water (max speed ~1e-7 m/s here), so rho0 to far better than 1e-6
            assert np.all(rho[kind != 0] == 1000.0)
            np.testing.assert_allclose(rho[kind == 0], 1000.0, rtol=1e-6)
        else:
            # summation: the kernel sum at the snapshot's own positions (nothing else writes it),
            # here recomputed pair by pair for a sample of particles
            sample = np.arange(0, n, max(1, n // 60))
            r = np.linalg.norm(x[sample, None, :] - x[None, :, :], axis=2)
            w = np.vectorize(lambda d: kernel_value(0, d, 1.3 * dx))(r)
            np.testing.assert_allclose(rho[sample], 1000.0 * dx * dx * w.sum(axis=1), rtol=1e-12)
            # on the lattice, in a complete support: rho0 to the cubic spline's lattice sum at
            # h = 1.3 dx, 1 within 1e-4 (tests/unit/test_gradients.py)
            deep = (kind == 0) & (y < 0.5 - 3 * dx) & (y > 3 * dx) & (x[:, 0] > 3 * dx) \
                & (x[:, 0] < 1.0 - 3 * dx)
            assert deep.sum() > 50
            np.testing.assert_allclose(rho[deep], 1000.0, rtol=1e-4)
        assert f["probes/time"].shape == (1,) and f["probes/p_probe"].shape == (1,)
    xdmf = out.with_suffix(".xdmf").read_text()
    assert f"{out.name}:/snapshots/000000/position" in xdmf and "Polyvertex" in xdmf


def test_petsc_options_reach_the_solver(tmp_path):
    s, _ = run_still_water(tmp_path, "--ny", "20", "-ksp_type", "bcgs", "-pc_type", "jacobi",
                           "-ksp_rtol", "1e-9", "-ksp_max_it", "777")
    assert (s["solver"]["ksp_type"], s["solver"]["pc_type"]) == ("bcgs", "jacobi")
    assert s["solver"]["rtol"] == 1e-9 and s["solver"]["max_it"] == 777


def test_sealed_full_tank_is_hydrostatic_up_to_a_constant(tmp_path):
    # no free surface: only Neumann and inner rows, a pure-Neumann problem whose constant the
    # assembly fixes by pinning one particle (isph_r_method.md 4). The walls' Neumann rows
    # remove the linear modes, so one pin makes the matrix regular, and the rows are exact for
    # the linear field: as for the open tank, the error (mean offset removed) is solver-level
    s, out = run_still_water(tmp_path, "--ny", "20", "--closed", "true", "-ksp_rtol", "1e-10")
    assert s["solver"]["all_converged"] and s["solver"]["direct_fallbacks"] == 0
    # one pin at t = 0 and one in each step: the run's count covers every solve
    cor = s["corrections"]
    assert cor["initial_solve"]["pinned_blocks"] == 1
    assert cor["total"]["pinned_blocks"] == cor["steps_with"]["pinned_blocks"] == s["steps"] - 1
    assert s["metrics"]["p_error_max_rel"] < 1e-5
    with h5py.File(out) as f:
        g = f["particles"]
        fl = g["kind"][...] == 0
        # the pinned particle is inside the water, not flagged as a free surface
        assert not g["free_surface"][...][fl].any()


def test_sealed_tank_keeps_one_pin_per_step(tmp_path):
    s, out = run_still_water(tmp_path, "--ny", "10", "--closed", "true", "--dt", "0.005",
                             "--t-end", "0.1")
    with h5py.File(out) as f:
        assert (f["steps"]["pinned_blocks"][...] == 1).all()
    # hydrostatic balance holds: spurious speeds far below sqrt(g h) (the open tank's stress
    # criterion, 1e-3 sqrt(g h))
    assert s["time_stepping"]["u_max"] < 1e-3 * (9.81 * 0.5) ** 0.5


def test_droplet_with_no_neighbours_falls_freely(tmp_path):
    # one particle 0.3 m above the water: no neighbour within the support, so no pressure
    # force, and the scheme integrates constant gravity exactly (u* = u + g dt, x += dt (u +
    # u*) / 2): the deviation from Y - g t^2 / 2 is rounding only
    s, out = run_still_water(tmp_path, "--ny", "10", "--droplet", "0.5,0.8", "--dt", "0.0025",
                             "--t-end", "0.15")
    assert s["solver"]["all_converged"]
    with h5py.File(out) as f:
        t = f["probes"]["time"][...]
        y = f["probes"]["droplet_y"][...]
        gid = json.loads(f["meta"].attrs["info"])["droplet_gid"]
        g = f["particles"]
        k = np.flatnonzero(g["gid"][...] == gid)[0]
        # its row is a block of its own with no Dirichlet row (the fixed detector of this case
        # does not flag it), so the assembly pins it: p = 0, the ambient pressure it should have
        assert g["row_type"][k] == 3 and g["pressure"][k] == 0.0
        assert (f["steps"]["pinned_blocks"][...] == 1).all()
    assert t[-1] == pytest.approx(0.15) and len(t) == 61
    np.testing.assert_allclose(y, 0.8 - 0.5 * 9.81 * t ** 2, rtol=0, atol=1e-9)


def test_steps_record_the_fluid_pressure_range(tmp_path):
    """/steps keeps the fluid's pressure range at every step (criteria such as "never below
    -1 atm" need every step, not the snapshots); the summary gives its extremes over the run.
    The last row is the final state's range, and in still water the largest pressure is the
    hydrostatic one at the deepest fluid particle: rho g times its depth below the top row,
    whose Dirichlet rows hold p = 0 (within the 1 % of the stress criterion)."""
    s, out = run_still_water(tmp_path, "--ny", "10", "--dt", "0.005", "--t-end", "0.05")
    with h5py.File(out) as f:
        p_min, p_max = f["steps"]["p_min"][...], f["steps"]["p_max"][...]
        g = f["particles"]
        fl = g["kind"][...] == 0
        p, y = g["pressure"][...][fl], g["position"][...][fl, 1]
    assert p_min[-1] == p.min() and p_max[-1] == p.max()
    assert s["time_stepping"]["p_min"] == p_min.min()
    assert s["time_stepping"]["p_max"] == p_max.max()
    assert p_max[-1] == pytest.approx(1000.0 * 9.81 * (y.max() - y.min()), rel=0.01)


def test_summary_and_stderr_name_a_step_longer_than_the_spacing(tmp_path):
    """time_stepping.courant_max is dt u_max / dx at its largest step, an upper bound of the
    spacings the fastest particle moved in a step, and a run where it passed 1 says so once on
    stderr (the step then does not resolve the motion: design findings, tenth and thirteenth
    passes). The free-falling droplet is the fastest particle and its speed is g t exactly
    (test above): 4 steps of 0.04 s to 0.16 s at dx = 0.05 give 0.04 * 9.81 * 0.16 / 0.05 =
    1.256, above the 1.10 spacings it falls in its last step."""
    out, summ = tmp_path / "c.h5", tmp_path / "c.json"
    p = run_cli(["run", "still_water", "--ny", "10", "--droplet", "0.5,0.8", "--dt", "0.04",
                 "--t-end", "0.16", "--output", str(out), "--summary", str(summ), "--quiet"])
    assert p.returncode == 0, p.stderr
    ts = json.loads(summ.read_text())["time_stepping"]
    with h5py.File(out) as f:
        moved = np.abs(np.diff(f["probes"]["droplet_y"][...])).max() / 0.05
    assert 1.0 < moved <= ts["courant_max"]
    assert ts["courant_max"] == pytest.approx(0.04 * 9.81 * 0.16 / 0.05, rel=1e-9)
    assert ts["courant_max_time"] == pytest.approx(0.16)
    assert p.stderr.count("dt u_max / dx reached") == 1
    assert "smaller --dt" in p.stderr
    # the same droplet at a step that keeps it within a spacing: no warning
    p = run_cli(["run", "still_water", "--ny", "10", "--droplet", "0.5,0.8", "--dt", "0.01",
                 "--t-end", "0.16", "--output", str(out), "--summary", str(summ), "--quiet"])
    assert p.returncode == 0, p.stderr
    assert json.loads(summ.read_text())["time_stepping"]["courant_max"] < 1.0
    assert "dt u_max / dx" not in p.stderr
