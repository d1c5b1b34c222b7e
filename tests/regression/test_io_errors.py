"""OS errors on the files a run writes (issue 15, item 5): one message naming the file and the
cause, never a traceback.

Found before the run (a folder that cannot be created, a file system that takes no files, a
target that is a folder): exit 2 and nothing written. Hit during the run (disk full while
writing a snapshot, a checkpoint or the summary): exit 3, the last checkpoint kept and named,
and restartable; no half-written file looks like a result.

A full disk is made in the process: a driver replaces isph_petsc.paths.write_fully (every byte
of the HDF5 files, the summary and the XDMF sidecar goes through it) by one that raises ENOSPC
for the files matching FULL_PATTERN from step FULL_FROM_STEP on, then runs the command line as
a user would. One test uses the kernel's own limit instead (RLIMIT_FSIZE: EFBIG)."""
import errno
import os
import shutil
import subprocess
import sys

import h5py
import pytest

from conftest import ROOT, run_cli

BASE = ["run", "still_water", "--ny", "10", "--quiet"]
MKDIR = os.mkdir
DRIVER = r"""
import errno, fnmatch, os, sys
import isph_petsc.output as O
import isph_petsc.paths as P
pattern, first = os.environ["FULL_PATTERN"], int(os.environ["FULL_FROM_STEP"])
full = [first <= 0]
write, append_step = P.write_fully, O.RunWriter.append_step
def full_write(fd, data, offset):
    if full[0] and fnmatch.fnmatch(os.readlink(f"/proc/self/fd/{fd}"), pattern):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    return write(fd, data, offset)
def step_row(self, values):
    if values["step"] >= first:
        full[0] = True
    return append_step(self, values)
P.write_fully = full_write
O.RunWriter.append_step = step_row
from isph_petsc.cli import main
sys.exit(main(sys.argv[1:]))
"""

LIMITED = r"""
import resource, sys
from mpi4py import MPI
resource.setrlimit(resource.RLIMIT_FSIZE, (int(sys.argv[1]), resource.RLIM_INFINITY))
from isph_petsc.cli import main
sys.exit(main(sys.argv[2:]))
"""


def run_full(args, pattern, from_step, launcher=(), **env):
    env = dict(os.environ, FULL_PATTERN=pattern, FULL_FROM_STEP=str(from_step), **env)
    return subprocess.run([*launcher, sys.executable, "-c", DRIVER, *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)


def one_error(p):
    """The single error line of a failed command (and no traceback)."""
    assert "Traceback" not in p.stderr, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if "error:" in ln]
    assert len(lines) == 1, p.stderr
    return lines[0]


def listing(folder):
    return sorted(os.path.relpath(os.path.join(d, f), folder)
                  for d, ds, fs in os.walk(folder) for f in fs + ds)


# ----------------------------------------------------------------------------- before the run
def test_output_under_a_regular_file_is_refused_before_the_run(tmp_path):
    (tmp_path / "afile").write_text("x")
    out = tmp_path / "afile" / "sub" / "x.h5"
    p = run_cli(BASE + ["--t-end", "0.05", "--output", str(out)])
    assert p.returncode == 2, p.stderr
    line = one_error(p)
    assert f"cannot write the output '{out}'" in line
    assert f"'{tmp_path / 'afile'}' is a file, not a folder" in line
    assert "choose another --output" in line
    assert listing(tmp_path) == ["afile"]


def test_summary_under_a_regular_file_is_refused_before_the_run(tmp_path):
    (tmp_path / "afile").write_text("x")
    summary = tmp_path / "afile" / "s.json"
    p = run_cli(BASE + ["--t-end", "0.05", "--output", str(tmp_path / "out" / "x.h5"),
                        "--summary", str(summary)])
    assert p.returncode == 2, p.stderr
    line = one_error(p)
    assert f"cannot write the summary '{summary}'" in line and "choose another --summary" in line
    assert "is a file, not a folder" in line
    assert listing(tmp_path) == ["afile"]            # not even the output's folder


def test_plot_out_under_a_regular_file_is_refused(tmp_path):
    out = tmp_path / "x.h5"
    assert run_cli(BASE + ["--t-end", "0", "--output", str(out)]).returncode == 0
    before = listing(tmp_path)
    (tmp_path / "afile").write_text("x")
    p = run_cli(["plot", str(out), "--out", str(tmp_path / "afile" / "plots")])
    assert p.returncode == 2, p.stderr
    line = one_error(p)
    assert f"cannot write the plots to '{tmp_path / 'afile' / 'plots'}'" in line
    assert "is a file, not a folder" in line and "choose another --out" in line
    assert listing(tmp_path) == sorted(before + ["afile"])


def test_output_that_is_a_folder_is_refused(tmp_path):
    (tmp_path / "x.h5").mkdir()
    p = run_cli(BASE + ["--t-end", "0", "--output", str(tmp_path / "x.h5")])
    assert p.returncode == 2, p.stderr
    assert "is a folder; choose another --output" in one_error(p)
    assert listing(tmp_path) == ["x.h5"]


# a file system that takes no folder from us: procfs (ENOENT), sysfs (EPERM, EACCES or EROFS,
# depending on the system); skipped where the folder can be made after all
@pytest.mark.parametrize("folder", ["/proc/isph_test", "/sys/isph_test"])
def test_output_on_a_file_system_that_takes_no_files(tmp_path, folder):
    try:
        os.mkdir(folder)
    except OSError:
        pass
    else:
        os.rmdir(folder)
        pytest.skip(f"{folder} can be created here")
    out = f"{folder}/out.h5"
    p = run_cli(BASE + ["--t-end", "0", "--output", out, "--summary", str(tmp_path / "s.json")])
    assert p.returncode == 2, p.stderr
    line = one_error(p)
    assert f"cannot write the output '{out}': the folder '{folder}' cannot be created (" in line
    assert not os.path.exists(folder) and listing(tmp_path) == []


@pytest.mark.parametrize("err, text", [(errno.EROFS, " (Read-only file system)"),
                                       (errno.ENOSPC, ": disk full (No space left on device)")])
def test_read_only_or_full_file_system_found_before_the_run(tmp_path, monkeypatch, err, text):
    """The pre-run check itself (in the process): a folder that cannot be made, and a probe file
    that cannot be written."""
    from isph_petsc import paths
    monkeypatch.chdir(ROOT)                          # paths outside it are shown whole

    def refuse(*a, **k):
        raise OSError(err, os.strerror(err))
    monkeypatch.setattr(paths.os, "mkdir", refuse)
    msg = paths.check_writable([("output", str(tmp_path / "new" / "x.h5"), "--output", "file")])
    assert msg == (f"cannot write the output '{tmp_path / 'new' / 'x.h5'}': the folder "
                   f"'{tmp_path / 'new'}' cannot be created{text}; choose another --output")
    monkeypatch.setattr(paths.os, "mkdir", MKDIR)
    monkeypatch.setattr(paths, "write_fully", refuse)
    msg = paths.check_writable([("summary", str(tmp_path / "a" / "b" / "s.json"), "--summary",
                                 "file")])
    assert msg.startswith(f"cannot write the summary '{tmp_path / 'a' / 'b' / 's.json'}': no "
                          f"file can be written in the folder '{tmp_path / 'a' / 'b'}'{text}")
    assert listing(tmp_path) == []                   # the folders it made are gone again


# ----------------------------------------------------------------------------- during the run
def checkpoint_state(path):
    with h5py.File(path, "r") as f:
        return int(f["meta"].attrs["step"]), float(f["meta"].attrs["time"])


def restart_runs_to_the_end(tmp_path, chk, t_end):
    out = tmp_path / "re" / "re.h5"
    r = run_cli(BASE + ["--t-end", t_end, "--restart", str(chk), "--output", str(out)])
    assert r.returncode == 0, r.stderr
    with h5py.File(out, "r") as f:
        assert f["meta"].attrs["status"] == "complete"
        assert abs(float(f["meta"].attrs["time"]) - float(t_end)) < 1e-12


def test_disk_full_while_writing_a_snapshot_keeps_the_last_checkpoint(tmp_path):
    out = tmp_path / "x.h5"
    p = run_full(BASE + ["--t-end", "0.3", "--output", str(out)], "*/x.h5.partial", 8)
    assert p.returncode == 3, p.stderr
    line = one_error(p)
    chk = tmp_path / "x.checkpoint.h5"
    step, t = checkpoint_state(chk)
    assert 0 < step < 8
    assert (f"cannot write the output '{out}.partial': disk full (No space left on device) "
            "while writing the snapshot at step 8, t = ") in line
    assert (f"the last checkpoint, {chk} at t = {t:.6g} s, is kept: free space and go on with "
            f"--restart {chk}") in line
    # nothing looks like a result
    assert sorted(os.listdir(tmp_path)) == ["x.checkpoint.h5", "x.h5.partial"]
    restart_runs_to_the_end(tmp_path, chk, "0.3")


def test_disk_full_while_writing_a_checkpoint_keeps_the_previous_one(tmp_path):
    out = tmp_path / "x.h5"
    p = run_full(BASE + ["--t-end", "0.3", "--output", str(out)], "*/x.checkpoint.h5.tmp", 8)
    assert p.returncode == 3, p.stderr
    line = one_error(p)
    chk = tmp_path / "x.checkpoint.h5"
    step, t = checkpoint_state(chk)
    assert 0 < step < 8
    assert f"cannot write the checkpoint '{chk}': disk full (No space left on device) while " \
           "writing the checkpoint at step " in line
    assert f"the last checkpoint, {chk} at t = {t:.6g} s, is kept" in line
    assert f"Partial output kept as {out}.partial." in line
    assert sorted(os.listdir(tmp_path)) == ["x.checkpoint.h5", "x.h5.partial"]   # no .tmp
    with h5py.File(f"{out}.partial", "r") as f:
        assert f["meta"].attrs["status"].startswith("failed: cannot write the checkpoint")
    restart_runs_to_the_end(tmp_path, chk, "0.3")


def test_disk_full_before_the_first_checkpoint_says_there_is_none(tmp_path):
    out = tmp_path / "x.h5"
    p = run_full(BASE + ["--t-end", "0.1", "--output", str(out)], "*/x.h5.partial", 1)
    assert p.returncode == 3, p.stderr
    line = one_error(p)
    assert "while writing the snapshot at step 1," in line
    assert "there is no checkpoint to go on from: free space and run again" in line
    assert sorted(os.listdir(tmp_path)) == ["x.h5.partial"]


def test_disk_full_on_the_summary_leaves_no_half_file(tmp_path):
    out = tmp_path / "x.h5"
    p = run_full(BASE + ["--t-end", "0.05", "--output", str(out)], "*/x.summary.json.tmp", 0)
    assert p.returncode == 3, p.stderr
    line = one_error(p)
    assert (f"cannot write the summary '{tmp_path / 'x.summary.json'}': disk full (No space left "
            f"on device) at the end of the run; the output {out} is complete") in line
    assert sorted(os.listdir(tmp_path)) == ["x.checkpoint.h5", "x.h5", "x.xdmf"]
    with h5py.File(out, "r") as f:
        assert f["meta"].attrs["status"] == "complete"


def test_file_size_limit_of_the_kernel_stops_the_run_cleanly(tmp_path):
    """A real OS error (EFBIG from RLIMIT_FSIZE, no fault injection) in the growing output; the
    checkpoints stay below the limit. The limit is set once MPI is up (its shared memory
    segments are larger). 400 kB: the output reaches it after the first checkpoint (t = 0.07
    s) and before the end; each /steps column is a chunked dataset of its own (the energy
    budget's columns moved the first snapshot of this run past 300 kB)."""
    out = tmp_path / "x.h5"
    p = subprocess.run([sys.executable, "-c", LIMITED, "400000", *BASE, "--t-end", "0.3",
                        "--output", str(out)], cwd=ROOT, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 3, p.stderr
    line = one_error(p)
    assert f"cannot write the output '{out}.partial': file size limit reached (File too " \
           "large) while writing" in line
    chk = tmp_path / "x.checkpoint.h5"
    step, t = checkpoint_state(chk)
    assert f"the last checkpoint, {chk} at t = {t:.6g} s, is kept: raise the file size " \
           "limit" in line
    assert not out.exists() and not (tmp_path / "x.summary.json").exists()
    restart_runs_to_the_end(tmp_path, chk, "0.3")


@pytest.mark.skipif(shutil.which("mpirun") is None, reason="mpirun not found")
def test_disk_full_on_rank_0_ends_every_rank_cleanly(tmp_path):
    """Rank 0 alone writes: the failure reaches rank 1 at the snapshot (no hang, no abort)."""
    out = tmp_path / "x.h5"
    p = run_full(BASE + ["--t-end", "0.3", "--output", str(out)], "*/x.h5.partial", 8,
                 launcher=("mpirun", "-n", "2", "--oversubscribe"), OMPI_ALLOW_RUN_AS_ROOT="1",
                 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    assert p.returncode == 3, p.stdout + p.stderr
    line = one_error(p)
    assert "while writing the snapshot at step 8," in line and "is kept" in line
    assert "aborting" not in p.stderr
    step, _ = checkpoint_state(tmp_path / "x.checkpoint.h5")
    assert 0 < step < 8
