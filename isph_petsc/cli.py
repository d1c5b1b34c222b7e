"""Command line: ``isph-petsc run CASE [--PARAM VALUE ...] [--output F.h5] [--summary F.json]
[--quiet] [PETSc options]``, ``isph-petsc cases``, ``isph-petsc plot F.h5 [--out DIR]``.

Application flags have two dashes; single-dash options (``-ksp_type bcgs``) go to PETSc's options
database untouched, so any PETSc option works as in any PETSc program. Exit codes: 0 success,
2 bad input (one message naming the value and the fix; also a file the run cannot write, found
before it starts), 3 a pressure solve that did not converge, a blow-up (non-finite values,
collapsed time step) or a write that failed during the run (disk full, ...).
"""
import os
import sys
import time

from .config import (ConfigError, case_parameters, config_tokens, flags_with_values, read_config,
                     resolve)
from .petsc_setup import split_petsc_args

RUN_FLAGS = {"--output", "--summary", "--restart", "--checkpoint-interval", "--retry-half-dt"}
USAGE = ("usage: isph-petsc run CASE [--PARAM VALUE ...] [--output FILE.h5] [--summary FILE.json] "
         "[--checkpoint-interval S] [--restart FILE.checkpoint.h5] [--retry-half-dt N] [--quiet] "
         "[PETSc options]\n       isph-petsc run [CASE] --config FILE.toml [overrides ...]\n"
         "       isph-petsc cases\n       isph-petsc plot FILE.h5 [--out DIR]")


def _launch_rank():
    """This process's rank under mpirun (Open MPI, MPICH/PMI, PMIx), known before MPI starts:
    messages are printed once, by rank 0."""
    for k in ("OMPI_COMM_WORLD_RANK", "PMIX_RANK", "PMI_RANK"):
        if os.environ.get(k, "").isdigit():
            return int(os.environ[k])
    return 0


def _err(msg, code=2):
    if _launch_rank() == 0:
        print(f"isph-petsc: error: {msg}", file=sys.stderr)
    return code


# a parameter the case derives from its geometry (default None): where its value sits in the
# scene the case builds with every default
_DERIVED = {"dx": "dx", "t_end": "t_end", "dt": "fixed_dt", "snapshot_every": "snapshot_every"}


def case_defaults(case):
    """{parameter: the value a run that leaves it unset uses}: the resolved configuration's
    values (the case's DEFAULTS and rules) and, for the values the case derives from its
    geometry, those of the scene it builds with every default."""
    from .runner import build_scene
    config = resolve(case)
    out = dict(config.params)
    derived = [name for name, v in out.items() if v is None]
    if derived:
        scene = build_scene(case, config)
        for name in derived:
            if name in _DERIVED:
                out[name] = getattr(scene, _DERIVED[name])
            elif name in scene.info:
                out[name] = scene.info[name]
    return out


def _show(name, v):
    """A default as `isph-petsc cases` prints it."""
    if v is None:
        return {"dt": "adaptive", "snapshot_every": "t_end/40"}.get(name, "none")
    if isinstance(v, tuple) and not v:
        return "none"
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def print_case(case):
    """The case's name, description and parameters with the default values a run uses."""
    print(f"{case.NAME}: {case.DESCRIPTION}")
    resolved = case_defaults(case)
    for p in case_parameters(case):
        shown = _show(p.name, resolved.get(p.name))
        extra = f" [{'|'.join(map(str, p.choices))}]" if p.choices else ""
        print(f"    {p.flag:<14} {p.type.__name__:<6} default {shown:<10} {p.help}{extra}")


RUN_OPTIONS_HELP = (
    "run options: --output FILE.h5 (default results/CASE.h5), --summary FILE.json (default "
    "beside the output), --checkpoint-interval SECONDS (simulated; default t_end/10, 0 = none; "
    "written to FILE.checkpoint.h5), --restart FILE.checkpoint.h5, --retry-half-dt N (a step "
    "that blows up or whose solve fails is taken again with half the dt, up to N times; "
    "default 0), --config FILE.toml (a run file: case = \"NAME\" and the tables [params], "
    "[run], [petsc]; flags given on the command line override it), --quiet; plus any PETSc "
    "option, e.g. -ksp_type bcgs -pc_type jacobi")


def cmd_cases():
    """`isph-petsc cases`: every case with its parameters and their default values."""
    from .cases import all_cases
    for case in all_cases():
        print_case(case)
    print(RUN_OPTIONS_HELP)
    return 0


def _take_config(argv):
    """(path or None, argv without --config PATH); ConfigError if it is given twice or empty."""
    path, rest, i = None, [], 0
    while i < len(argv):
        tok = argv[i]
        key, eq, val = tok.partition("=")
        if key == "--config":
            if path is not None:
                raise ConfigError("--config is given twice; give one run file (flags on the "
                                  "command line override its entries)")
            if not eq:
                if i + 1 >= len(argv) or argv[i + 1].startswith("-"):
                    raise ConfigError("--config needs a file: --config FILE.toml")
                val = argv[i + 1]
                i += 1
            if not val:
                raise ConfigError("--config needs a file: --config FILE.toml")
            path = val
        else:
            rest.append(tok)
        i += 1
    return path, rest


class _Usage(Exception):
    """A bad command line: the message for the user (exit 2)."""


def _case_and_tokens(argv):
    """(case module, its parameter declarations, application tokens, PETSc tokens) of a run's
    arguments, the run file's entries first (the command line's flags come later and override
    them). Raises _Usage or ConfigError."""
    from .cases import CASE_MODULES, load
    origin = ""
    cfg_path, argv = _take_config(argv)
    cfg = read_config(cfg_path) if cfg_path is not None else None
    if cfg is not None and cfg["case"] is not None:
        if argv and not argv[0].startswith("-") and argv[0] != cfg["case"]:
            raise _Usage(f"run {argv[0]} contradicts case = {cfg['case']!r} in --config "
                         f"{cfg_path!r}; give the case in one place")
        if not argv or argv[0].startswith("-"):
            argv = [cfg["case"]] + argv
            origin = f" (case = in --config {cfg_path!r})"
    if not argv or argv[0].startswith("-"):
        raise _Usage("run needs a case name: one of " + ", ".join(CASE_MODULES) + "\n" + USAGE)
    name = argv[0]
    try:
        case = load(name)
    except KeyError:
        raise _Usage(f"unknown case {name!r}{origin}; the cases are: {', '.join(CASE_MODULES)} "
                     "(isph-petsc cases lists their parameters)") from None
    params_def = case_parameters(case)
    app, petsc = split_petsc_args(argv[1:], flags_with_values(params_def) | RUN_FLAGS)
    if cfg is not None:
        ptoks, rtoks, xtoks = config_tokens(cfg, params_def, name, cfg_path)
        app, petsc = ptoks + rtoks + app, xtoks + petsc
    return case, app, petsc


def _run_options(case, app):
    """(run options, parameter tokens, whether --help was asked) from the application tokens:
    --output, --summary, --restart, --checkpoint-interval, --retry-half-dt and --quiet."""
    run_opts = {"output": os.path.join("results", f"{case.NAME}.h5"), "summary": None,
                "quiet": False, "restart": None, "checkpoint-interval": None,
                "retry-half-dt": "0"}
    rest = []
    i = 0
    while i < len(app):
        tok = app[i]
        key, eq, val = tok.partition("=")
        if key in RUN_FLAGS:
            if not eq:
                if i + 1 >= len(app):
                    raise _Usage(f"{key} needs a value")
                val = app[i + 1]
                i += 1
            run_opts[key[2:]] = val
        elif tok == "--quiet":
            run_opts["quiet"] = True
        elif tok in ("--help", "-h"):
            return run_opts, rest, True
        else:
            rest.append(tok)
        i += 1
    return run_opts, rest, False


def _checked_run_options(run_opts):
    """The run options converted and checked: (output, summary path, checkpoint interval or
    None, restart or None, retries). ConfigError names a bad value and the fix."""
    out = run_opts["output"]
    if not out.endswith((".h5", ".hdf5")):
        raise ConfigError(f"--output {out!r}: give a file name ending in .h5")
    summary = run_opts["summary"] or os.path.splitext(out)[0] + ".summary.json"
    chk = run_opts["checkpoint-interval"]
    if chk is not None:
        try:
            chk = float(chk)
        except ValueError:
            chk = -1.0
        if not chk >= 0.0:
            raise ConfigError(f"--checkpoint-interval {run_opts['checkpoint-interval']!r}: "
                              "give the simulated seconds between checkpoints (>= 0; 0 = none)")
    retry = run_opts["retry-half-dt"]
    if not (retry.isdigit() and int(retry) <= 10):
        raise ConfigError(f"--retry-half-dt {retry!r}: give how many times a failed step may "
                          "be retried with half the time step (an integer 0-10)")
    # the restart file is read whole before the run writes its own checkpoints
    return out, summary, chk, run_opts["restart"], int(retry)


def cmd_run(argv):
    """`isph-petsc run CASE ...`: resolves the configuration, checks the files the run will
    write, runs it and prints the summary; returns the exit code (0, 2 bad input, 3 a failed
    run)."""
    try:
        case, app, petsc = _case_and_tokens(argv)
        run_opts, rest, want_help = _run_options(case, app)
        if want_help:
            print_case(case)
            print(RUN_OPTIONS_HELP)
            return 0
        config = resolve(case, rest)
        out, summary, chk, restart, retry = _checked_run_options(run_opts)
    except (_Usage, ConfigError) as e:
        return _err(str(e))
    from .petsc_setup import init_petsc
    PETSc = init_petsc(petsc)
    from .paths import check_writable
    # every file the run writes must be writable before it starts (rank 0 writes them all)
    problem = None
    if PETSc.COMM_WORLD.getRank() == 0:
        problem = check_writable([("output", out, "--output", "file"),
                                  ("summary", summary, "--summary", "file")])
    if PETSc.COMM_WORLD.getSize() > 1:
        problem = PETSc.COMM_WORLD.tompi4py().bcast(problem)
    if problem:
        return _err(problem)
    code, result = _execute(PETSc, case, config, out, summary, run_opts["quiet"], restart, chk,
                            retry, petsc)
    if code == 0 and not run_opts["quiet"] and PETSc.COMM_WORLD.getRank() == 0:
        print_summary(result, out, summary)
    return code


def _execute(PETSc, case, config, out, summary, quiet, restart, chk, retry, petsc):
    """Runs and turns every way a run can fail into its exit code and one message: (code,
    summary dict or None)."""
    from .paths import WriteError
    from .pressure import PressureSolveError
    from .runner import run
    from .time_control import SimulationError
    try:
        return 0, run(case, config, out, summary, quiet=quiet, restart=restart,
                      checkpoint_interval=chk, retry_half_dt=retry)
    except ConfigError as e:
        return _err(str(e)), None
    except (PressureSolveError, SimulationError) as e:     # decided on all ranks together
        return _err(f"{e} Partial output kept as {out}.partial.", 3), None
    except WriteError as e:                                 # raised on all ranks together
        return _err(str(e), 3), None
    except PETSc.Error as e:
        lines = [ln.split("] ", 1)[-1].strip() for ln in str(e).splitlines() if ln.strip()]
        why = next((ln for ln in reversed(lines) if "Unable" in ln or "Unknown" in ln), lines[-1])
        return _err(f"PETSc rejected the options: {why} (PETSc error {e.ierr}); check the PETSc "
                    f"options given: {' '.join(petsc) or '(none)'}", 2), None
    except Exception:
        if PETSc.COMM_WORLD.getSize() == 1:
            raise
        # a failure on one rank only would leave the others waiting in a collective call:
        # report it and end the whole job
        import traceback
        traceback.print_exc()
        print(f"isph-petsc: error: rank {PETSc.COMM_WORLD.getRank()} failed (traceback above); "
              "aborting all ranks", file=sys.stderr, flush=True)
        PETSc.COMM_WORLD.tompi4py().Abort(4)


def print_summary(s, out, summary_path):
    """The summary's main figures on stdout (solver, corrections, stage times, metrics)."""
    sol = s["solver"]
    print(f"summary: {s['case']}  fluid {s['n_fluid']}  wall {s['n_wall']}  ranks {s['ranks']}  "
          f"steps {s['steps']}  wall time {s['wall_time_s']:.3f} s")
    print(f"  solver {sol['ksp_type']}/{sol['pc_type']} rtol {sol['rtol']:g}: iterations mean "
          f"{sol['iterations_mean']:.1f} max {sol['iterations_max']}, all converged "
          f"{sol['all_converged']}" + (f" ({sol['krylov_failures']} Krylov failure(s), "
                                       f"{sol['direct_fallbacks']} rescued by the direct LU)"
                                       if sol.get("krylov_failures") else ""))
    total = s.get("corrections", {}).get("total", {})
    acted = [f"{k} {v}" for k, v in total.items()
             if v and k not in ("mls_quadratic", "krylov_failures", "direct_fallbacks")]
    if acted:
        print("  corrections over the run: " + ", ".join(acted))
    print("  stages [s]: " + ", ".join(f"{k} {v:.4f}" for k, v in s["stage_times_s"].items()))
    for k, v in s["metrics"].items():
        print(f"  {k}: {v if not isinstance(v, float) else f'{v:.6g}'}")
    print(f"  output: {out}  summary: {summary_path}")


def cmd_plot(argv):
    """`isph-petsc plot FILE.h5 [--out DIR]`: the run's figures; returns the exit code."""
    from .plot import plot_file
    if not argv:
        return _err("plot needs an HDF5 file: isph-petsc plot FILE.h5 [--out DIR]")
    path, out = argv[0], None
    if "--out" in argv:
        k = argv.index("--out")
        if k + 1 >= len(argv):
            return _err("--out needs a directory")
        out = argv[k + 1]
    from .paths import check_writable
    out_dir = out or os.path.dirname(os.path.abspath(path))
    problem = check_writable([("plots", out_dir, "--out", "folder")])
    if problem:
        return _err(problem)
    start = time.time()
    try:
        files = plot_file(path, out)
    except OSError as e:
        failed = _failed_plot(e, out_dir, path, start)
        if failed is not None:
            return _err(failed, 3)
        return _err(f"cannot plot {path!r}: {e}")
    except (KeyError, ConfigError) as e:
        return _err(f"cannot plot {path!r}: {e}")
    for f in files:
        print(f)
    return 0


def _failed_plot(e, out_dir, path, start):
    """The message for a plot that could not be written (None: ``e`` is not such a failure,
    e.g. an unreadable input). A half-written figure is removed."""
    import errno
    from .paths import cause, fix, show
    name = getattr(e, "filename", None)
    folder = os.path.abspath(out_dir)
    removed = ""
    if name is not None:               # the figure could not be opened: nothing was written
        if os.path.dirname(os.path.abspath(name)) != folder:
            return None
    elif e.errno not in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO):
        return None
    else:                              # failed while writing: the newest figure is half of one
        stem = os.path.splitext(os.path.basename(path))[0] + "_"
        try:
            cands = [os.path.join(folder, f) for f in os.listdir(folder)
                     if f.startswith(stem) and f.endswith(".png")]
            cands = [f for f in cands if os.path.getmtime(f) >= start - 1.0]
        except OSError:
            cands = []
        if cands:
            name = max(cands, key=os.path.getmtime)
            try:
                os.remove(name)
                removed = " (the half-written file was removed)"
            except OSError:
                pass
    what = f"the plot {show(name)!r}" if name else f"the plots to {show(folder)!r}"
    return (f"cannot write {what}: {cause(e.errno, e.strerror or str(e))}{removed}; "
            f"{fix(e.errno)} and plot again")


def main(argv=None):
    """The isph-petsc command: run, cases, plot, --version; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(USAGE)
        return 0 if argv else 2
    cmd, rest = argv[0], argv[1:]
    if cmd == "run":
        return cmd_run(rest)
    if cmd == "cases":
        return cmd_cases()
    if cmd == "plot":
        return cmd_plot(rest)
    if cmd == "--version":
        from . import __version__
        print(__version__)
        return 0
    return _err(f"unknown command {cmd!r}\n{USAGE}")
