"""What a run's summary and HDF5 file say about the run (issue 15): every correction the scheme
made, counted per step in /steps and over the whole run in the summary, and the provenance of
the result (commit, versions, command line, machine, date)."""
import json
import h5py
import numpy as np

from conftest import check_provenance, run_cli
from isph_petsc.run_summary import CORRECTION_COUNTERS


def dam_break(tmp_path, *extra):
    # dam break b at 10x20 with 4 times the seed's dt (inside the stable range measured in
    # bench/results/stress.md, dt* <= 0.064) to t sqrt(g/h) = 8: through the impact, where the
    # wall guard, the shift's cap and velocity limit and the interpolation rows all act
    out = tmp_path / "d.h5"
    p = run_cli(["run", "dam_break", "--dx", "0.06", "--dt-star", "0.032", "--output", str(out),
                 "--quiet", *extra])
    assert p.returncode == 0, p.stderr
    return json.loads((tmp_path / "d.summary.json").read_text()), out


def test_inner_rows_falling_back_to_interpolation_are_counted(tmp_path):
    # quadratic rows up to the surface (--surface-mls same): some fits in the splash fail and
    # their rows become interpolation rows, counted in the summary and per step
    s, out = dam_break(tmp_path, "--surface-mls", "same")
    total = s["corrections"]["total"]["inner_to_interp"]
    assert total > 0
    with h5py.File(out) as f:
        assert int(f["steps/inner_to_interp"][...].sum()) == total


def test_counters_cover_the_run_and_sum_over_the_steps(tmp_path):
    s, out = dam_break(tmp_path)
    cor = s["corrections"]
    assert set(CORRECTION_COUNTERS) <= set(cor["total"])
    with h5py.File(out) as f:
        steps = f["steps"]
        n = steps["step"].shape[0]
        assert n == s["steps"] - 1                 # one row per time step (the t = 0 solve apart)
        for k in CORRECTION_COUNTERS:
            col = steps[k][...]
            assert col.shape == (n,), k
            assert int(col.sum()) == cor["total"][k], k
            assert int(col.max()) == cor["max_per_step"][k], k
            assert int(np.count_nonzero(col)) == cor["steps_with"][k], k
        # the running total of lost particles agrees with the per-step counts
        assert steps["lost_particles_so_far"][-1] == steps["lost_particles"][...].sum()
        assert int(f["solver/direct_fallback"][...].sum()) == s["solver"]["direct_fallbacks"]
    # a violent flow through the impact makes the scheme act: the counters are live, not zeros
    # (inner_to_interp counts quadratic fits that fall back to interpolation; with the linear
    # rows near the surface, the default, none does in this run)
    for k in ("wall_guard_moves", "shift_capped", "shift_velocity_limited", "row_bias_unscaled",
              "uncorrected_gradients", "mls_shepard"):
        assert cor["total"][k] > 0, k
    assert s["time_stepping"]["lost_particles"] == cor["total"]["lost_particles"]
    assert s["time_stepping"]["wall_guard_moves"] == cor["total"]["wall_guard_moves"]
    # the MLS evaluations cover every solve, the t = 0 one included
    mls = s["mls_evaluations"]
    assert mls["quadratic"] == cor["total"]["mls_quadratic"] + cor["initial_solve"]["mls_quadratic"]
    assert s["solver"]["solves"] == s["steps"]
    assert s["solver"]["all_converged"] == (s["solver"]["krylov_failures"] == 0)


def test_provenance_in_the_summary_and_the_hdf5_meta(tmp_path):
    out = tmp_path / "s.h5"
    p = run_cli(["run", "still_water", "--ny", "10", "--output", str(out), "--quiet",
                 "-ksp_type", "bcgs"])
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "s.summary.json").read_text())
    check_provenance(s["provenance"], "still_water")
    assert s["provenance"]["petsc_options"] == "-ksp_type bcgs"
    with h5py.File(out) as f:
        meta = json.loads(f["meta"].attrs["provenance"])
    assert meta == s["provenance"]
