"""Lengths that are not a whole number of spacings dx (issue 15, item 6): the cases fill them
with the nearest whole number of particles on the dx lattice, report the size really filled
(info, a warning once) and still refuse what cannot be built; whole lengths are unchanged."""
import json
import math

import h5py
import numpy as np
import pytest
from types import MappingProxyType

from conftest import run_cli
from isph_petsc.cases import dam_break, sloshing, still_water
from isph_petsc.config import ConfigError, RunConfig, resolve
from isph_petsc.geometry import lattice_count, lattice_fill
from isph_petsc.particles import FLUID
from isph_petsc.runner import build_scene, numerics_from

# PySPH's dam_break_2d column: 1 m x 2 m in a 4 m tank, dx = 0.03 m (33.33 and 66.67 spacings)
PYSPH = {"l": 1.0, "h": 2.0, "w": 4.0, "dx": 0.03}
PYSPH_ARGS = ["--l", "1", "--h", "2", "--w", "4", "--dx", "0.03"]
WARN_L = ("warning: --l 1 m is not a whole number of spacings dx = 0.03 m (33.33); filled with "
          "33 particles: the column is 0.99 m wide (-1.0 %)")
WARN_H = ("warning: --h 2 m is not a whole number of spacings dx = 0.03 m (66.67); filled with "
          "67 particles: the column is 2.01 m high (+0.5 %)")


def params(case, **over):
    """The case's resolved configuration with the parameters ``over`` given."""
    values = dict(resolve(case).params)
    values.update(over)
    return RunConfig(case.NAME, MappingProxyType(values), frozenset(over))


def build(case, **over):
    """The case's own build (no runner: ConfigError as the case raises it)."""
    prm = params(case, **over).params
    return case.build(prm, numerics_from(prm))


def fluid_x(scene):
    return scene.particles.x[scene.particles.kind == FLUID]


# --- geometry.lattice_fill / lattice_count ----------------------------------------------------

def test_lattice_fill_whole_length_is_returned_unchanged():
    for length, dx in ((1.2, 0.015), (0.6, 0.015), (0.05715, 0.05715 / 40), (1.0, 0.025)):
        f = lattice_fill(length, dx, "--l", "the column is {} m wide")
        assert f.warning is None
        assert f.length is length                  # the requested float itself, not count dx
        assert f.count == round(length / dx)
    # within the 1e-6 relative tolerance counts as whole
    f = lattice_fill(1.0 + 1e-8, 0.01, "--l", "{}")
    assert (f.count, f.warning) == (100, None)


def test_lattice_fill_rounds_to_the_nearest_count_and_says_so():
    f = lattice_fill(1.0, 0.03, "--l", "the column is {} m wide")
    assert f.count == 33 and f.length == 33 * 0.03 and f.warning == WARN_L
    f = lattice_fill(2.0, 0.03, "--h", "the column is {} m high")
    assert f.count == 67 and f.length == 67 * 0.03 and f.warning == WARN_H
    f = lattice_fill(0.01, 0.03, "--l", "{}")      # never fewer than one spacing
    assert f.count == 1 and f.length == 0.03
    # a tiny difference still shows n and the difference in enough digits
    f = lattice_fill(1.00001, 0.025, "--length", "the tank is {} m long", unit="spacings")
    assert f.count == 40 and "(40.0004)" in f.warning and "(-1.0e-03 %)" in f.warning


def test_lattice_count_still_refuses_a_non_whole_length():
    assert lattice_count(1.2, 0.015, "tank length") == 80
    with pytest.raises(ValueError, match="not a whole number of particle spacings"):
        lattice_count(1.0, 0.03, "tank length")


# --- dam break --------------------------------------------------------------------------------

def test_dam_break_pysph_column_is_filled_with_the_nearest_counts(capsys):
    scene = build_scene(dam_break, params(dam_break, **PYSPH))
    info, dx = scene.info, 0.03
    assert (info["nx"], info["ny"]) == (33, 67)
    assert (info["l_requested"], info["h_requested"]) == (1.0, 2.0)
    assert info["l"] == pytest.approx(0.99, rel=1e-12)
    assert info["h"] == pytest.approx(2.01, rel=1e-12)
    assert scene.dx == dx
    x = fluid_x(scene)
    assert len(x) == 33 * 67
    # on the dx lattice (x, y = dx ... count dx), each of volume dx^2
    assert np.allclose(np.unique(np.round(x[:, 0] / dx, 9)), np.arange(1, 34))
    assert np.allclose(np.unique(np.round(x[:, 1] / dx, 9)), np.arange(1, 68))
    assert np.all(scene.particles.vol == dx * dx)
    # the physics uses the column that is there: probe at 0.1833 h, time scale sqrt(h/g)
    assert info["probe_p1"] == [4.0, pytest.approx(dam_break.PROBE_HEIGHT * 2.01)]
    assert scene.time_scale == pytest.approx(math.sqrt(2.01 / 9.81))
    assert scene.probes["p1"].y == pytest.approx(dam_break.PROBE_HEIGHT * 2.01)
    # the warnings: in the scene, in info, printed once each
    assert scene.warnings == [WARN_L, WARN_H]
    assert info["geometry_warnings"] == [WARN_L, WARN_H]
    err = capsys.readouterr().err
    assert err.count(WARN_L) == 1 and err.count(WARN_H) == 1


def test_dam_break_whole_sizes_give_no_warning_and_the_same_particles(capsys):
    for over, nx, ny in (({}, 80, 40), ({"preset": "a"}, 40, 80), ({"dx": 0.06}, 20, 10),
                         ({"l": 1.0, "h": 2.0, "w": 4.0, "dx": 0.05}, 20, 40)):
        prm = params(dam_break, **over)
        scene = build_scene(dam_break, prm)
        info = scene.info
        assert scene.warnings == [] and "geometry_warnings" not in info
        assert (info["nx"], info["ny"]) == (nx, ny)
        assert len(fluid_x(scene)) == nx * ny
        # the requested sizes themselves, bit for bit
        assert info["l"] == info["l_requested"] and info["h"] == info["h_requested"]
    assert "warning" not in capsys.readouterr().err


def test_dam_break_refusals_check_the_counts_filled():
    # --h 2 fills 2.01 m: taller than a 2 m tank
    with pytest.raises(ConfigError, match=r"--tank-height 2 m is below the column height --h 2 m, "
                                          r"filled 2.01 m; raise --tank-height or lower --h"):
        build(dam_break, tank_height=2.0, **PYSPH)
    # 0.6 / 0.35 = 1.7 fills 2 particles
    with pytest.raises(ConfigError, match=r"--dx 0.35 m leaves fewer than 4 particles across the "
                                          r"column \(2 across 0.6 m\); use --dx <= 0.15"):
        build(dam_break, dx=0.35)
    # 0.1 / 0.0294 = 3.4 fills 3; 0.1 / 0.0278 = 3.6 fills 4, which is built
    with pytest.raises(ConfigError, match=r"fewer than 4 particles across the column \(3 across"):
        build(dam_break, l=0.1, h=0.6, dx=0.1 / 3.4)
    scene = build_scene(dam_break, params(dam_break, l=0.1, h=0.6, dx=0.1 / 3.6))
    assert scene.info["nx"] == 4
    # the tank must hold the filled column plus two spacings: 1.19 m fills 1.2 m
    with pytest.raises(ConfigError, match=r"--w 1.2 m: the tank must be longer than the column "
                                          r"\(--l 1.19 m, filled 1.2 m\)"):
        build(dam_break, l=1.19, w=1.2, dx=0.03)


# --- sloshing and still water -----------------------------------------------------------------

def test_sloshing_dx_fills_the_nearest_number_of_rows(capsys):
    scene = build_scene(sloshing, params(sloshing, depth=0.295, dx=0.01))
    info = scene.info
    assert scene.dx == 0.01 and info["ny"] == 29
    assert info["depth"] == pytest.approx(0.29) and info["depth_requested"] == 0.295
    assert fluid_x(scene)[:, 1].max() == pytest.approx(0.29)
    assert scene.time_scale == pytest.approx(math.sqrt(0.29 / 9.81))
    assert len(scene.warnings) == 1 and "the fill is 0.29 m deep (-1.7 %)" in scene.warnings[0]
    assert capsys.readouterr().err.count("warning: --depth 0.295 m") == 1
    # whole: dx = depth / ny as with --ny, no warning
    scene = build_scene(sloshing, params(sloshing, dx=0.006))
    assert scene.warnings == [] and scene.dx == 0.12 / 20 and scene.info["depth"] == 0.12
    # fewer than 4 rows (the --ny minimum) is refused
    with pytest.raises(ConfigError, match=r"--dx 0.035 m leaves fewer than 4 particles over "
                                          r"the fill depth \(3 over --depth 0.12 m\); use --dx "
                                          r"<= 0.03"):
        build(sloshing, dx=0.035)
    # a fill rounded up to the tank height is refused
    with pytest.raises(ConfigError, match=r"--depth 0.295 m must be below the tank --height "
                                          r"0.3 m \(filled 0.3 m"):
        build(sloshing, depth=0.295, height=0.3, dx=0.02)


def test_still_water_length_is_the_nearest_whole_number_of_spacings(capsys):
    scene = build_scene(still_water, params(still_water, ny=20, length=1.005))
    info = scene.info
    assert info["length"] == pytest.approx(1.0) and info["length_requested"] == 1.005
    assert len(fluid_x(scene)) == 39 * 20                   # as --length 1
    assert scene.particles.x[:, 0][scene.particles.kind != FLUID].max() == \
        pytest.approx(1.0 + 3 * 0.025)                      # right wall at 1 m, 3 dummy layers
    assert scene.warnings == [
        "warning: --length 1.005 m is not a whole number of spacings dx = 0.025 m (40.20); "
        "filled with 40 spacings: the tank is 1 m long (-0.5 %)"]
    assert capsys.readouterr().err.count("warning:") == 1
    scene = build_scene(still_water, params(still_water, ny=20))
    assert scene.warnings == [] and len(fluid_x(scene)) == 39 * 20
    assert scene.info["length"] == scene.info["length_requested"] == 1.0
    with pytest.raises(ConfigError, match=r"--length 0.06 m holds fewer than 2 fluid columns"):
        build(still_water, ny=20, length=0.06)


# --- through the CLI, as a user runs it -------------------------------------------------------

@pytest.fixture(scope="module")
def pysph_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fill") / "db.h5"
    p = run_cli(["run", "dam_break", *PYSPH_ARGS, "--t-end", "0", "--output", str(out), "--quiet"])
    return p, out


def test_cli_runs_the_pysph_column_and_warns_once(pysph_run):
    p, out = pysph_run
    assert p.returncode == 0, p.stderr
    assert p.stderr.count(WARN_L) == 1 and p.stderr.count(WARN_H) == 1
    assert "error:" not in p.stderr
    with h5py.File(out, "r") as f:
        info = json.loads(f["meta"].attrs["info"])
        n_fluid = int(f["meta"].attrs["n_fluid"])
    assert n_fluid == 33 * 67
    assert (info["nx"], info["ny"]) == (33, 67)
    assert info["l"] == pytest.approx(0.99) and info["h"] == pytest.approx(2.01)
    assert (info["l_requested"], info["h_requested"]) == (1.0, 2.0)
    assert info["geometry_warnings"] == [WARN_L, WARN_H]


def test_cli_summary_carries_the_actual_sizes(pysph_run):
    p, out = pysph_run
    assert p.returncode == 0, p.stderr
    s = json.loads(out.with_name("db.summary.json").read_text())
    assert s["n_fluid"] == 33 * 67
    assert s["info"]["l"] == pytest.approx(0.99) and s["info"]["h"] == pytest.approx(2.01)
    assert s["info"]["geometry_warnings"] == [WARN_L, WARN_H]
