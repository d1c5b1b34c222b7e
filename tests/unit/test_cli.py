"""Bad input gets one clear message naming the value and the fix, a non-zero exit, and no
output that could be mistaken for a result."""
import json

import h5py
import pytest

from conftest import run_cli
from isph_petsc.petsc_setup import split_petsc_args

BAD = [
    (["run", "nosuch"], 2, "unknown case 'nosuch'"),
    (["run", "still_water", "--ny", "0"], 2, "--ny 0: must be >= 2"),
    (["run", "still_water", "--ny", "abc"], 2, "--ny 'abc': expected int"),
    (["run", "still_water", "--jitter", "0.5"], 2, "--jitter 0.5: must be <= 0.3"),
    (["run", "still_water", "--dx", "-0.01"], 2, "--dx -0.01: must be > 0"),
    (["run", "still_water", "--dx", "0.02"], 2, "contradicts --ny 50"),
    (["run", "still_water", "--depth", "0.5", "--length", "0.06", "--ny", "20"], 2,
     "--length 0.06 m holds fewer than 2 fluid columns at dx = 0.025 m (1); use --length >= 0.075"),
    (["run", "still_water", "--bogus", "3"], 2, "unknown parameter '--bogus'"),
    (["run", "still_water", "--ny"], 2, "--ny needs a value"),
    (["run", "still_water", "--kernel", "gauss"], 2, "must be one of cubic, wendland"),
    (["run", "still_water", "--t-end", "-1"], 2, "--t-end -1.0: must be >= 0 s"),
    (["run", "still_water", "--gamma", "nan"], 2, "--gamma nan: must be a finite number"),
    (["run", "still_water", "--ny", "20", "-ksp_type", "foo"], 2, "Unable to find requested KSP type foo"),
    (["run", "still_water", "--ny", "20", "-pc_type", "nosuchpc"], 2, "Unable to find requested PC type nosuchpc"),
    (["run", "still_water", "--ny", "20", "-pc_type", "none", "-ksp_max_it", "2",
      "-isph_no_direct_fallback"], 3, "did not converge: DIVERGED_MAX_IT after 2 iterations"),
    (["frobnicate"], 2, "unknown command 'frobnicate'"),
    (["run", "dam_break", "--probe", "p9=1"], 2, "expected NAME=X,Y"),
    (["run", "dam_break", "--probe", "p1=3.2,0.1"], 2, "taken by a built-in probe"),
    (["run", "dam_break", "--probe", "q=99,0.1"], 2, "is outside the tank"),
    (["run", "dam_break", "--w", "1.0"], 2, "must be longer than the column"),
    (["run", "dam_break", "--preset", "c"], 2, "--preset 'c': must be one of a, b"),
    (["run", "dam_break", "--l", "1", "--h", "2", "--w", "4", "--dx", "0.03", "--tank-height", "2"],
     2, "--tank-height 2 m is below the column height --h 2 m, filled 2.01 m"),
    (["run", "dam_break", "--dx", "0"], 2, "--dx 0.0: must be > 0 m"),
    (["run", "dam_break", "--h", "2", "--tank-height", "1"], 2,
     "--tank-height 1 m is below the column height --h 2 m"),
    (["run", "sloshing", "--depth", "2"], 2, "--depth 2 m must be below the tank --height"),
    (["run", "solitary_wave", "--ny", "1"], 2, "--ny 1: must be >= 4"),
    (["run", "still_water", "--snapshot-every", "0"], 2, "--snapshot-every 0.0: must be > 0 s"),
    (["run", "still_water", "--checkpoint-interval", "-1"], 2, "--checkpoint-interval '-1'"),
    (["run", "still_water", "--retry-half-dt", "11"], 2, "--retry-half-dt '11'"),
    (["run", "still_water", "--restart", "/nonexistent.checkpoint.h5"], 2, "/nonexistent.checkpoint.h5"),
    (["run", "still_water", "--droplet", "0.5"], 2, "--droplet '0.5': expected X,Y in metres"),
    (["run", "still_water", "--droplet", "0.5,0.51"], 2, "must be more than a kernel support"),
    (["run", "still_water", "--droplet", "0.0,0.8"], 2, "from the side walls"),
    (["run", "still_water", "--closed", "true", "--droplet", "0.5,0.8"], 2,
     "--droplet needs a free surface"),
    (["run", "still_water", "--config", "/nonexistent.toml"], 2,
     "--config '/nonexistent.toml': no such file"),
    (["run", "still_water", "--config"], 2, "--config needs a file"),
    (["run", "still_water", "--config="], 2, "--config needs a file"),
    (["run", "still_water", "--droplet", "0.5,5"], 2, "more than twice the tank length"),
]

# malformed run files: (file text, what the one message must say); the file is run as
# isph-petsc run --config FILE.toml
BAD_CONFIG = [
    ('case = "still_water"\n[params]\nny = = 3\n', "not valid TOML: Invalid value (at line 3"),
    ('case = "still_water"\n[params]\nnyy = 3\n',
     "[params] nyy is not a parameter of case 'still_water'"),
    ('case = "still_water"\n[params]\nny = "ten"\n', "[params] ny: --ny 'ten': expected int"),
    ('case = "still_water"\n[params]\nny = 1\n', "[params] ny: --ny 1: must be >= 2"),
    ('case = "still_water"\n[params]\nny = [10, 20]\n', "[params] ny = [10, 20]: give one value"),
    ('case = "still_water"\n[paramz]\nny = 3\n', "unknown entry 'paramz'"),
    ('case = "still_water"\nparams = 3\n', "params must be a table"),
    ('case = 3\n', "case = 3 must be a case name in quotes"),
    ('case = "nosuch"\n', "unknown case 'nosuch' (case = in --config"),
    ('case = "still_water"\n[run]\nquiet = 1\n', "[run] quiet = 1 must be true or false"),
    ('case = "still_water"\n[run]\noutputt = "a.h5"\n', "[run] outputt is not a run option"),
    ('case = "still_water"\n[petsc]\n"-ksp_type" = "cg"\n', "is not a PETSc option name"),
    ('case = "still_water"\n[params]\nny = 10\nt_end = 0\n[petsc]\nksp_rtoll = 1e-6\n',
     "PETSc option(s) -ksp_rtoll given but not read"),
    ('\x00\xff\xfe binary', "not a text file"),
    ('case = "still_water"\n[run]\nretry_half_dt = 11\n', "[run] retry_half_dt = 11: give how"),
    ('case = "still_water"\n[run]\ncheckpoint_interval = -1\n',
     "[run] checkpoint_interval = -1: give the simulated seconds"),
    ('case = "still_water"\n[run]\noutput = "a.txt"\n', "[run] output = 'a.txt': give a file"),
]


@pytest.mark.parametrize("text,message", BAD_CONFIG, ids=[str(i) for i in range(len(BAD_CONFIG))])
def test_malformed_run_file_is_reported_clearly(tmp_path, text, message):
    cfg = tmp_path / "run.toml"
    cfg.write_bytes(text.encode("latin-1"))
    out = tmp_path / "o.h5"
    p = run_cli(["run", "--config", str(cfg), "--output", str(out), "--quiet"])
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert message in p.stderr, p.stderr
    assert str(cfg) in p.stderr or "PETSc option" in p.stderr      # names the file
    assert p.stderr.count("error:") == 1
    assert not out.exists() and not (tmp_path / "o.summary.json").exists()


def test_run_file_sets_case_params_and_solver_and_the_command_line_overrides_it(tmp_path):
    cfg = tmp_path / "study.toml"
    cfg.write_text('# a solver study\ncase = "still_water"\n[params]\nny = 10\nt_end = 0\n'
                   f'[run]\noutput = "{tmp_path / "a.h5"}"\nquiet = true\n'
                   '[petsc]\nksp_type = "bcgs"\npc_type = "jacobi"\nksp_rtol = 1e-8\n')
    p = run_cli(["run", "--config", str(cfg)])
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "a.summary.json").read_text())
    assert (s["solver"]["ksp_type"], s["solver"]["pc_type"], s["solver"]["rtol"]) == \
        ("bcgs", "jacobi", 1e-8)
    assert s["n_fluid"] == 10 * 19               # ny = 10 over 0.5 m: dx 0.05, 19 columns
    # flags after the file override it; the case may be repeated if it agrees
    p = run_cli(["run", "still_water", "--config", str(cfg), "--ny", "12", "-pc_type", "ilu",
                 "--output", str(tmp_path / "b.h5")])
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "b.summary.json").read_text())
    assert (s["solver"]["ksp_type"], s["solver"]["pc_type"]) == ("bcgs", "ilu")
    assert s["n_fluid"] == 12 * 23
    p = run_cli(["run", "dam_break", "--config", str(cfg), "--output", str(tmp_path / "c.h5")])
    assert p.returncode == 2 and "run dam_break contradicts case = 'still_water'" in p.stderr


@pytest.mark.parametrize("args,code,message", BAD, ids=[" ".join(b[0][1:]) or b[0][0] for b in BAD])
def test_bad_input_is_reported_clearly(tmp_path, args, code, message):
    out = tmp_path / "o.h5"
    p = run_cli(args + ["--output", str(out), "--quiet"] if args[0] == "run" else args)
    assert p.returncode == code, (p.returncode, p.stderr)
    assert message in p.stderr
    assert p.stderr.count("error:") == 1
    assert not out.exists() and not (tmp_path / "o.summary.json").exists()
    if code == 3:   # a failed solve leaves the partial file, marked as failed
        with h5py.File(str(out) + ".partial", "r") as f:
            assert f["meta"].attrs["status"].startswith("failed")


@pytest.mark.parametrize("opts,unused", [
    (["-ksp_rtoll", "1e-3"], "-ksp_rtoll"),                                  # a typo
    (["-ksp_type", "bcgs", "-ksp_gmres_restart", "60"], "-ksp_gmres_restart"),  # wrong method
    (["-pc_type", "jacobi", "-pc_factor_levels", "1"], "-pc_factor_levels")])   # wrong PC
def test_unused_petsc_option_stops_the_run(tmp_path, opts, unused):
    p = run_cli(["run", "dam_break", "--dx", "0.06", "--output", str(tmp_path / "o.h5"), "--quiet",
                 *opts])
    assert p.returncode == 2, p.stderr
    assert f"PETSc option(s) {unused} given but not read" in p.stderr
    assert p.stderr.count("error:") == 1
    assert not (tmp_path / "o.h5").exists() and not (tmp_path / "o.summary.json").exists()


def test_petsc_options_read_later_are_not_flagged(tmp_path):
    # -ksp_converged_reason and the hypre options are read in the solve and the PC set-up
    p = run_cli(["run", "still_water", "--ny", "20", "--output", str(tmp_path / "o.h5"), "--quiet",
                 "-ksp_converged_reason", "-pc_type", "hypre", "-pc_hypre_type", "boomeramg",
                 "-pc_hypre_boomeramg_strong_threshold", "0.5"])
    assert p.returncode == 0, p.stderr
    assert "not read" not in p.stderr


def test_cases_lists_parameters_and_defaults():
    p = run_cli(["cases"])
    assert p.returncode == 0
    assert "still_water" in p.stdout and "--ny" in p.stdout and "default 50" in p.stdout


def test_split_petsc_args():
    app, petsc = split_petsc_args(
        ["--ny", "30", "-ksp_type", "bcgs", "-ksp_monitor", "--gamma", "-0.1", "-ksp_atol", "-1e-3",
         "--quiet", "-pc_type", "ilu"], {"--ny", "--gamma"})
    assert app == ["--ny", "30", "--gamma", "-0.1", "--quiet"]
    assert petsc == ["-ksp_type", "bcgs", "-ksp_monitor", "-ksp_atol", "-1e-3", "-pc_type", "ilu"]


def test_failed_krylov_solve_falls_back_to_direct_lu_and_says_so(tmp_path):
    out = tmp_path / "f.h5"
    p = run_cli(["run", "still_water", "--ny", "20", "-pc_type", "none", "-ksp_max_it", "2",
                 "--output", str(out), "--quiet"])
    assert p.returncode == 0, p.stderr
    assert "DIVERGED_MAX_IT after 2 iterations; solved with a direct LU" in p.stderr
    s = json.loads((tmp_path / "f.summary.json").read_text())
    sol = s["solver"]
    # the rescue is reported, and a rescued solve is not a converged one
    assert sol["direct_fallbacks"] == 1 and sol["direct_fallback_steps"] == [0]
    assert sol["krylov_failures"] == 1 and sol["krylov_failure_steps"] == [0]
    assert sol["all_converged"] is False
    assert s["metrics"]["p_error_max_rel"] < 1e-9       # the LU answer is exact hydrostatics
    with h5py.File(out) as f:
        assert f["solver/direct_fallback"][...].tolist() == [1]
        assert f["solver/reason"][0] < 0                # PETSc's own reason, DIVERGED_MAX_IT


def test_unused_petsc_option_stops_a_restarted_run_too(tmp_path):
    p = run_cli(["run", "dam_break", "--dx", "0.06", "--t-end", "0.02", "--checkpoint-interval",
                 "0.01", "--output", str(tmp_path / "a.h5"), "--quiet"])
    assert p.returncode == 0, p.stderr
    p = run_cli(["run", "dam_break", "--dx", "0.06", "--t-end", "0.04", "--restart",
                 str(tmp_path / "a.checkpoint.h5"), "--output", str(tmp_path / "b.h5"), "--quiet",
                 "-ksp_rtoll", "1e-3"])
    assert p.returncode == 2 and "PETSc option(s) -ksp_rtoll given but not read" in p.stderr
