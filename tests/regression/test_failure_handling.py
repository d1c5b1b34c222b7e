"""Failure handling (issue 7, item 2): a non-finite value stops the run with a message that
names the step, the time, the stage and the likely cause; the last checkpoint stays intact and
restartable; --retry-half-dt N takes a failed step again with half the time step.

The failure is made on purpose: a driver replaces the pressure-gradient kernel of the correction
stage by one that writes a NaN into a fluid particle's gradient on chosen calls (the k-th step's
correction), then runs the command line as a user would."""
import json
import os
import subprocess
import sys

import h5py
import pytest
import numpy as np

from conftest import ROOT

DRIVER = """
import os, sys
import numpy as np
import isph_petsc.stages.projection as st
orig = st.corrected_gradient
first, count = int(os.environ["NAN_AT_CALL"]), int(os.environ["NAN_CALLS"])
value = float(os.environ.get("POISON", "nan"))
calls = [0]
def poisoned(x, vol, p, rows, nbr_ptr, nbr_idx, h, kernel, grad, *rest):
    orig(x, vol, p, rows, nbr_ptr, nbr_idx, h, kernel, grad, *rest)
    calls[0] += 1
    if first <= calls[0] < first + count:
        grad[np.flatnonzero(rows)[0], 0] = value
st.corrected_gradient = poisoned
from isph_petsc.cli import main
sys.exit(main(sys.argv[1:]))
"""
# dam break b at 10x20 with the seed's fixed step: 40 steps to t = 0.079 s, a checkpoint every
# 10 steps
DT = 0.008 * (0.6 / 9.81) ** 0.5
BASE = ["run", "dam_break", "--dx", "0.06", "--t-end", repr(40 * DT), "--checkpoint-interval",
        repr(10 * DT * (1 - 1e-9)), "--quiet"]


def run_poisoned(tmp_path, at_call, calls, *extra, name="db", value="nan", base=BASE):
    out = tmp_path / f"{name}.h5"
    env = dict(os.environ, NAN_AT_CALL=str(at_call), NAN_CALLS=str(calls), POISON=value)
    p = subprocess.run([sys.executable, "-c", DRIVER, *base, "--output", str(out), *extra],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    return p, out


def test_nan_names_step_stage_and_cause_and_keeps_the_checkpoint(tmp_path):
    p, out = run_poisoned(tmp_path, 25, 10 ** 6)
    assert p.returncode == 3, p.stderr
    err = p.stderr
    assert "step 25," in err and "'correct' stage" in err and "Likely cause:" in err, err
    assert "--retry-half-dt" in err
    assert err.count("error:") == 1
    # no result file, the partial output is marked as failed
    assert not out.exists() and not (tmp_path / "db.summary.json").exists()
    with h5py.File(str(out) + ".partial") as f:
        assert f["meta"].attrs["status"].startswith("failed")
    # the last checkpoint (step 20) is intact, and a restart from it runs on (unpoisoned)
    chk = tmp_path / "db.checkpoint.h5"
    with h5py.File(chk) as f:
        assert int(f["meta"].attrs["step"]) == 20
    r = subprocess.run([sys.executable, "-m", "isph_petsc", "run", "dam_break", "--dx", "0.06",
                        "--t-end", repr(40 * DT), "--restart", str(chk), "--output",
                        str(tmp_path / "re.h5"), "--quiet"], cwd=ROOT, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "re.summary.json").read_text())["steps"] == 41


def test_retry_with_half_dt_recovers_a_one_off_failure(tmp_path):
    p, out = run_poisoned(tmp_path, 25, 1, "--retry-half-dt", "1")
    assert p.returncode == 0, p.stderr
    assert "step 25 failed" in p.stderr and "taking it again with dt =" in p.stderr
    s = json.loads((tmp_path / "db.summary.json").read_text())
    ts = s["time_stepping"]
    assert ts["retries"] == 1 and ts["retried_steps"] == [25]
    # one half step more, the run still ends at t_end
    assert s["steps"] == 42
    assert np.isclose(ts["dt_min"], 0.5 * DT)
    with h5py.File(out) as f:
        assert np.isclose(f["steps"]["time"][-1], 40 * DT)


def test_retry_gives_up_after_n_halvings(tmp_path):
    p, out = run_poisoned(tmp_path, 25, 10 ** 6, "--retry-half-dt", "2")
    assert p.returncode == 3
    assert "failed also with dt halved 2 time(s)" in p.stderr, p.stderr
    assert p.stderr.count("taking it again") == 2
    assert not out.exists()


def test_retry_is_refused_on_several_ranks_and_checked(tmp_path):
    from conftest import run_cli
    p = run_cli(["run", "still_water", "--ny", "10", "--retry-half-dt", "x",
                 "--output", str(tmp_path / "a.h5")])
    assert p.returncode == 2 and "--retry-half-dt 'x'" in p.stderr


@pytest.mark.parametrize("estimator", ["summation", "continuity"])
def test_a_particle_thrown_out_is_caught_in_the_step_that_threw_it(tmp_path, estimator):
    # a finite but absurd pressure gradient (-1e12 Pa/m along x: away from the left wall, so
    # the wall guard leaves it) throws one particle ~3e3 m in step 25, in still water, which has
    # no domain box to remove it. Unchecked, the next neighbour search tried to allocate a cell
    # grid reaching out to it (MemoryError, found with 30 % jitter); now step 25 itself stops
    # with the run's one message. With the carried density (the default) the throw's
    # divergence overflows that density in the same step, before the domain check, and the
    # message says so
    sw = ["run", "still_water", "--ny", "10", "--dt", "0.0025", "--t-end", "0.1", "--quiet",
          "--density-estimator", estimator]
    p, out = run_poisoned(tmp_path, 25, 1, value="-1e12", base=sw)
    assert p.returncode == 3, p.stderr
    err = p.stderr
    what = ("thrown out of the domain by the end of the step" if estimator == "summation"
            else "after the 'continuity' stage")
    assert "step 25," in err and what in err and "thrown" in err, err
    assert "Traceback" not in err and err.count("error:") == 1
    assert not out.exists()
    with h5py.File(str(out) + ".partial") as f:
        assert f["meta"].attrs["status"].startswith("failed")
    # and it is that step a retry takes again: the one-off poison is not repeated, so the
    # halved step goes through and the run ends at t_end
    p, out = run_poisoned(tmp_path, 25, 1, "--retry-half-dt", "1", value="-1e12", name="re",
                          base=sw)
    assert p.returncode == 0, p.stderr
    ts = json.loads((tmp_path / "re.summary.json").read_text())["time_stepping"]
    assert ts["retries"] == 1 and ts["retried_steps"] == [25]
