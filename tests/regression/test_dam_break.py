"""The projection time stepper on its cases: still water stays still, the stage list follows
the scene, a short dam break runs against Martin & Moyce, and a killed run leaves a readable
file."""
import json
import math
import os
import signal
import subprocess
import time

import h5py
import pytest
import numpy as np

from conftest import CLI, ROOT, run_cli

L_A = 0.05715                 # preset a column width (Martin & Moyce a = 2.25 in)


def summary_of(tmp_path, args, name="r"):
    out = tmp_path / f"{name}.h5"
    p = run_cli(["run"] + args + ["--output", str(out), "--quiet"])
    assert p.returncode == 0, p.stderr
    return json.loads((tmp_path / f"{name}.summary.json").read_text()), out


def test_stage_list_follows_the_scene(tmp_path):
    still, _ = summary_of(tmp_path, ["still_water", "--ny", "10", "--t-end", "0.05"], "s")
    assert still["stages"][:1] == ["predict"]
    for absent in ("viscosity", "move_walls", "free_surface", "shift"):
        assert absent not in still["stages"]       # nu = 0, fixed walls, the seed's fixed top row
    dam, _ = summary_of(tmp_path, ["dam_break", "--preset", "a", "--dx", str(L_A / 10),
                                   "--t-end", "0.01"], "d")
    for present in ("viscosity", "free_surface", "shift", "probes", "wall_guard"):
        assert present in dam["stages"]
    assert "move_walls" not in dam["stages"]
    bare, _ = summary_of(tmp_path, ["dam_break", "--preset", "a", "--dx", str(L_A / 10),
                                    "--t-end", "0.01", "--nu", "0", "--shifting", "0"], "b")
    assert "viscosity" not in bare["stages"] and "shift" not in bare["stages"]
    # the saving is visible: every stage is timed, skipped ones never appear
    assert set(bare["stages"]) <= set(bare["stage_times_s"])
    assert "viscosity" not in bare["stage_times_s"]


def test_still_water_stays_still(tmp_path):
    # 1 s of simulated time (about 130 steps). The hydrostatic field is an exact discrete
    # equilibrium except for the mixed source's density term, which sees the truncated kernel at
    # the free surface (gamma = 0.01): the spurious velocity must stay below 0.1 % of the wave
    # speed sqrt(g h) and the pressure within 1 % of rho g h.
    s, _ = summary_of(tmp_path, ["still_water", "--ny", "20", "--t-end", "1.0"])
    assert s["time_stepping"]["u_max"] < 1e-3 * math.sqrt(9.81 * 0.5)
    assert s["metrics"]["p_error_max_rel"] < 1e-2
    assert s["solver"]["all_converged"]


@pytest.mark.slow
def test_short_dam_break_front_against_martin_moyce(tmp_path):
    # preset a at 20 x 40 particles to T = t sqrt(2g/l) = 3.5 (220 steps of the seed's dt).
    # Martin & Moyce's points with T < 3 after the stated 0.15 shift in T: good SPH results are
    # within about 5 % (../shared/data/README.md); at this coarse resolution we allow 10 %.
    s, out = summary_of(tmp_path, ["dam_break", "--preset", "a", "--dx", str(L_A / 20)])
    m = s["metrics"]
    assert s["steps"] >= 200 and s["solver"]["all_converged"]
    assert len(m["front_error_rel"]) == 4
    assert m["front_error_max_rel"] < 0.10, m["front_error_rel"]
    assert m["volume_change_rel"] == 0.0
    with h5py.File(out) as f:
        front = f["probes/front"][...]
        # the front does not run back, except a step of a few spacings when the tip particle
        # detaches and becomes spray (it then leaves the main body the front is measured on)
        assert np.all(np.diff(front) > -3 * L_A / 20)
        assert f["meta"].attrs["status"] == "complete"
        assert f["steps/dt"].shape[0] == s["steps"] - 1


@pytest.mark.slow
def test_killed_run_leaves_a_readable_partial_file(tmp_path):
    out = tmp_path / "k.h5"
    p = subprocess.Popen(CLI + ["run", "dam_break", "--preset", "b", "--output", str(out), "--quiet"],
                         cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    partial = str(out) + ".partial"
    t0 = time.time()
    try:
        # the writer holds the file (HDF5 locks it), so wait by the clock: about 10 s into a
        # 50 s run, well past the first flushes (at least once per second of wall time)
        while not os.path.exists(partial) and time.time() - t0 < 120:
            time.sleep(0.2)
        time.sleep(10.0)
        assert p.poll() is None, "the run ended before it could be killed"
        os.kill(p.pid, signal.SIGKILL)
    finally:
        p.wait()
    assert not out.exists()
    with h5py.File(partial, "r") as f:
        assert f["meta"].attrs["status"] == "running"
        n = f["probes/time"].shape[0]
        assert n > 10 and f["probes/p1"].shape[0] == n and f["solver/iterations"].shape[0] == n
        assert "000000" in f["snapshots"] and f["particles/position"].shape[1] == 2
