"""The benchmarks' --quick versions run and write their tables (figures themselves are not
asserted: timings never are). The solver study must show every seed configuration converged."""
import json
import subprocess
import sys

from conftest import ROOT


def test_solver_study_quick(tmp_path):
    p = subprocess.run([sys.executable, "bench/solver_study.py", "--quick", "--out", str(tmp_path)],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    md = (tmp_path / "solver_study.md").read_text()
    for t in ("Table 4", "Table 5", "Table 6"):
        assert t in md
    assert "DIVERGED" not in md
    json.loads((tmp_path / "solver_study.json").read_text())


def test_assembly_timing_quick(tmp_path):
    p = subprocess.run([sys.executable, "bench/assembly_timing.py", "--quick", "--out", str(tmp_path)],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    res = json.loads((tmp_path / "assembly_timing.json").read_text())
    assert res["rows"][0]["unknowns"] == 5151


def test_moving_boundaries_quick(tmp_path):
    """Two short runs (solitary-wave maker, Faltinsen tank) through the study script; every run
    exits 0 and the table names each command."""
    p = subprocess.run([sys.executable, "bench/moving_boundaries_study.py", "--quick", "--only",
                        "solitary", "faltinsen", "--out", str(tmp_path)],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    runs = json.loads((tmp_path / "moving_boundaries_quick.json").read_text())
    runs = runs["runs"]
    assert len(runs) == 2 and all(r["returncode"] == 0 for r in runs)
    md = (tmp_path / "moving_boundaries_quick.md").read_text()
    assert "isph-petsc run solitary_wave" in md and "--preset faltinsen" in md


def test_size_scaling_quick(tmp_path):
    """Two small dam breaks per solver: the table has a row per size, an exponent per stage and
    the peak memory of each run."""
    p = subprocess.run([sys.executable, "bench/size_scaling.py", "--quick", "--out", str(tmp_path)],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    res = json.loads((tmp_path / "size_scaling_quick.json").read_text())
    assert set(res) == {"gmres+ilu (default)", "gmres+boomeramg"}
    for runs in res.values():
        assert [r["n_fluid"] for r in runs] == [800, 1568]
        assert all(r["peak_rss_mb"] > 0 and r["solves"] > 1 for r in runs)
    md = (tmp_path / "size_scaling_quick.md").read_text()
    assert "exponent k" in md and (tmp_path / "size_scaling_quick.png").exists()


def test_solver_options_quick(tmp_path):
    """The solver-option variants run (the study's PETSc switches are accepted, not reported
    unused) and the table has a row per variant with its error against the tight reference."""
    p = subprocess.run([sys.executable, "bench/solver_options.py", "--quick", "--out", str(tmp_path)],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    res = json.loads((tmp_path / "solver_options_quick.json").read_text())
    assert len(res["rows"]) == 8
    for r in res["rows"]:
        assert r["fallbacks"] == 0 and r["front_max_diff"] < 1e-3     # rtol 1e-6 vs 1e-10


def test_pareto_quick(tmp_path):
    """The time-against-error sweep's subset: every problem gets a table, a figure and a
    non-empty Pareto front; the default GMRES+ILU(0) converges on every quick problem."""
    p = subprocess.run([sys.executable, "bench/pareto.py", "--quick", "--out", str(tmp_path)],
                       cwd=ROOT, capture_output=True, text=True, timeout=400)
    assert p.returncode == 0, p.stdout + p.stderr
    res = json.loads((tmp_path / "pareto_quick.json").read_text())
    assert set(res["problems"]) == {"still_water", "manufactured", "dam_break_a", "dam_break_b"}
    for name, d in res["problems"].items():
        n_res = len({r["n"] for r in d["rows"]})
        assert len(d["rows"]) == 12 * n_res and d["front"], name
        assert (tmp_path / d["figure"]).exists()
        assert all("error" in r for r in d["rows"] if (r["ksp"], r["pc"]) == ("gmres", "ilu")), name
    assert "Pareto front" in (tmp_path / "pareto_quick.md").read_text()


def test_seed_tables_quick(tmp_path):
    """Tables 7-9's runner on a tiny dam break: a row with all three methods and their ratios,
    and the restart-length and row-scaling runs that explain the rankings."""
    p = subprocess.run([sys.executable, "bench/seed_tables.py", "--quick", "--out", str(tmp_path)],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    res = json.loads((tmp_path / "seed_tables_quick.json").read_text())
    row = res["cases"]["dam_break"][0]
    assert set(row["ours"]) == {"gmres", "bcgs", "cgs"}
    assert len(res["explain"]) == 15
    # every variant either converged or names PETSc's reason (unequilibrated, unpreconditioned
    # CGS diverges); with ILU(0) all of them converge
    assert all(("iterations" in r) != ("failed" in r) for r in res["explain"])
    assert all("iterations" in r for r in res["explain"] if r["pc"] == "ilu")
    assert "Table 7" in (tmp_path / "seed_tables_quick.md").read_text()


def test_recommended_quick(tmp_path):
    """The acceptance comparison's runner: the default and its two alternatives run, and the
    table compares each with the default and with the seed's GMRES time."""
    p = subprocess.run([sys.executable, "bench/recommended.py", "--quick", "--out", str(tmp_path)],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    rows = json.loads((tmp_path / "recommended_quick.json").read_text())["rows"]
    assert [r["name"] for r in rows] == ["db100_ilu", "db100_bcgs", "db100_amg"]
    assert all(r["steps"] > 1 and r["fallbacks"] == 0 for r in rows)
    assert "vs seed GMRES" in (tmp_path / "recommended_quick.md").read_text()


def test_stress_quick(tmp_path):
    """The stress suite's short versions: every scenario is judged on its stated criteria. Still
    water (500 steps, and a 20 %-jittered start) must pass them all, and a solver capped at 5
    iterations must be caught both ways (LU fallbacks counted; without them exit 3 naming
    DIVERGED_MAX_IT). The coarse dam breaks and sloshing runs are reported, not asserted: their
    pass or fail is the suite's finding."""
    p = subprocess.run([sys.executable, "bench/stress.py", "--quick", "--out", str(tmp_path)],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    rows = {r["name"]: r for r in json.loads((tmp_path / "stress_quick.json").read_text())["rows"]}
    for name in ("still_water_500_steps", "still_water_jitter_0.2", "ksp_max_it_5_with_fallback",
                 "ksp_max_it_5_no_fallback", "closed_full_tank", "droplet_no_neighbours"):
        assert rows[name]["passed"], rows[name]["criteria"]
    assert all(r["criteria"] for r in rows.values())
    md = (tmp_path / "stress_quick.md").read_text()
    assert "| scenario | criterion | measured | pass |" in md and "Time-step sweeps" in md


def test_restart_equivalence_quick(tmp_path):
    """10 + 10 steps of a dam break and of sloshing, restarted on 1 and across 1 <-> 2 ranks:
    the serial restarts are bitwise equal, the cross-rank ones within rounding (1e-9 dx, the
    bound of test_restart)."""
    p = subprocess.run([sys.executable, "bench/restart_equivalence.py", "--quick", "--out",
                        str(tmp_path)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    rows = json.loads((tmp_path / "restart_equivalence_quick.json").read_text())["rows"]
    assert len(rows) == 8
    for r in rows:
        if "skipped" in r:
            continue
        assert r["same_particles"]
        if r["ranks"] == "1to1":          # (the no-restart 2-rank row is within rounding too)
            assert r["bitwise"], r
        assert r["dx_max_over_dx"] < 1e-9, r
