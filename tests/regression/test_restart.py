"""Checkpoint and restart: a run killed with SIGKILL mid-way and restarted from its last
checkpoint ends bitwise equal to the uninterrupted run (serial, same options: the checkpoint
holds the whole state, including the positions of the last neighbour search and the piston's
Newton warm start); a checkpoint written on 2 ranks restarts on 1 and one written on 1 restarts
on 2, equal to the uninterrupted serial run to the bounds of test_parallel (solver rtol 1e-12);
and bad restart files are refused with one clear message."""
import json
import os
import signal
import subprocess
import time

import h5py
import numpy as np
import pytest

from conftest import CLI, ROOT, run_cli
from test_parallel import MPIRUN, run_two


def fields(path):
    with h5py.File(path) as f:
        g = f["particles"]
        o = np.argsort(g["gid"][...])
        out = {k: g[k][...][o] for k in ("gid", "position", "velocity", "pressure", "kind")}
        for group in ("probes", "solver", "steps"):
            out.update({f"{group}_{k}": f[group][k][...] for k in f[group]})
        out["time"] = g.attrs["time"]
    return out


def kill_after_checkpoint(args, out, t_kill):
    """Starts the run, SIGKILLs it as soon as its checkpoint reaches t_kill; returns the
    checkpoint's time."""
    chk = os.path.splitext(str(out))[0] + ".checkpoint.h5"
    p = subprocess.Popen(CLI + ["run", *args, "--output", str(out), "--quiet",
                                "--checkpoint-interval", "0.02"], cwd=ROOT)
    t = 0.0
    try:
        while p.poll() is None:
            if os.path.exists(chk):
                try:
                    with h5py.File(chk, "r") as f:
                        t = float(f["meta"].attrs["time"])
                except OSError:
                    t = 0.0
                if t >= t_kill:
                    p.send_signal(signal.SIGKILL)
                    break
            time.sleep(0.01)
    finally:
        p.wait(timeout=60)
    assert p.returncode == -signal.SIGKILL, "the run ended before it could be killed"
    assert os.path.exists(str(out) + ".partial") and not os.path.exists(out)
    return chk, t


@pytest.mark.parametrize("args", [
    ["dam_break", "--dx", "0.04", "--t-end", "0.6"],
    ["sloshing", "--ny", "10", "--t-end", "0.6"],
    ["solitary_wave", "--ny", "6", "--t-end", "0.6"]], ids=["dam_break", "sloshing", "piston"])
@pytest.mark.slow
def test_killed_run_restarts_bitwise(tmp_path, args):
    full = tmp_path / "full.h5"
    r = run_cli(["run", *args, "--output", str(full), "--quiet"])
    assert r.returncode == 0, r.stderr
    chk, t = kill_after_checkpoint(args, tmp_path / "cut.h5", 0.1)
    rest = tmp_path / "rest.h5"
    r = run_cli(["run", *args, "--output", str(rest), "--quiet", "--restart", chk])
    assert r.returncode == 0, r.stderr
    a, b = fields(full), fields(rest)
    assert 0.1 <= t < 0.6 and a["time"] == b["time"]
    timing = ("solver_setup_time_s", "solver_solve_time_s")      # wall-clock, not state
    for k in a:
        if k not in timing:
            assert np.array_equal(a[k], b[k]), k   # bitwise; probe/solver/step histories too
    with h5py.File(rest) as f:
        assert f["meta"].attrs["restart_time"] == t
    # the restarted run's summary counts the whole run, the part before the restart included
    s_full = json.loads((tmp_path / "full.summary.json").read_text())
    s_rest = json.loads((tmp_path / "rest.summary.json").read_text())
    assert s_rest["corrections"] == s_full["corrections"]
    assert s_rest["mls_evaluations"] == s_full["mls_evaluations"]
    for k in ("solves", "all_converged", "krylov_failures", "direct_fallbacks"):
        assert s_rest["solver"][k] == s_full["solver"][k], k


@pytest.mark.slow
@pytest.mark.skipif(MPIRUN is None, reason="mpirun not found")
@pytest.mark.parametrize("first,second", [(2, 1), (1, 2)], ids=["2to1", "1to2"])
def test_restart_on_another_number_of_ranks(tmp_path, first, second):
    """Sloshing (moving tank): 25 fixed steps on `first` ranks, 25 more on `second`, against 50
    serial steps; dt fixed (--dt-star 0.008 with t_end a whole number of steps). Bounds as in
    test_parallel."""
    dx, H = 0.012, 0.12
    base = ["sloshing", "--ny", "10", "--dt-star", "0.008", "-ksp_rtol", "1e-12"]
    dt = 0.008 * np.sqrt(H / 9.81)
    t1, t2 = repr(25 * dt), repr(50 * dt)
    go = lambda n, args, out: (run_two(args, out) if n == 2 else
                               run_cli(["run", *args, "--output", str(out), "--quiet"]))
    r = go(1, base + ["--t-end", t2], tmp_path / "full.h5")
    assert r.returncode == 0, r.stderr
    r = go(first, base + ["--t-end", t1], tmp_path / "a.h5")
    assert r.returncode == 0, r.stderr
    r = go(second, base + ["--t-end", t2, "--restart", str(tmp_path / "a.checkpoint.h5")],
           tmp_path / "b.h5")
    assert r.returncode == 0, r.stderr
    a, b = fields(tmp_path / "full.h5"), fields(tmp_path / "b.h5")
    assert np.array_equal(a["gid"], b["gid"]) and np.array_equal(a["kind"], b["kind"])
    assert np.max(np.abs(a["position"] - b["position"])) < 1e-9 * dx
    assert np.max(np.abs(a["velocity"] - b["velocity"])) < 1e-9 * np.sqrt(9.81 * H)
    assert np.max(np.abs(a["pressure"] - b["pressure"])) < 1e-8 * 1000 * 9.81 * H
    assert np.allclose(a["probes_time"], b["probes_time"], rtol=0, atol=1e-12)
    assert np.max(np.abs(a["probes_p1"] - b["probes_p1"])) < 1e-8 * 1000 * 9.81 * H
    assert np.array_equal(a["steps_step"], b["steps_step"])


def test_bad_restart_files(tmp_path):
    args = ["dam_break", "--dx", "0.04", "--t-end", "0.04", "--output", str(tmp_path / "r.h5")]
    r = run_cli(["run", *args, "--restart", str(tmp_path / "missing.checkpoint.h5")])
    assert r.returncode == 2 and "no such file" in r.stderr
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not hdf5")
    r = run_cli(["run", *args, "--restart", str(junk)])
    assert r.returncode == 2 and "unreadable or incomplete checkpoint" in r.stderr
    ok = run_cli(["run", *args, "--quiet"])
    assert ok.returncode == 0, ok.stderr
    chk = str(tmp_path / "r.checkpoint.h5")
    r = run_cli(["run", "sloshing", "--output", str(tmp_path / "s.h5"), "--restart", chk])
    assert r.returncode == 2 and "checkpoint of case 'dam_break'" in r.stderr
    r = run_cli(["run", *args[:-2], "--gamma", "0.2", "--output", str(tmp_path / "q.h5"),
                 "--restart", chk])
    assert r.returncode == 2 and "--gamma 0.2" in r.stderr
    r = run_cli(["run", *args, "--checkpoint-interval", "-1"])
    assert r.returncode == 2 and "--checkpoint-interval" in r.stderr
    r = run_cli(["run", *args[:-2], "--output", str(tmp_path / "t.h5"), "--restart", chk])
    assert r.returncode == 2 and "give a later --t-end" in r.stderr     # already at t_end
