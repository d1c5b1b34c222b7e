"""The regression fingerprint (issue 16, tests/fingerprint.py): short runs of every case hash to
the values recorded in fingerprint.json, serially and on 2 ranks.

This is a guard for changes meant to keep the results bit for bit (restructuring, renaming),
not a check of the physics: the expected hashes are this code's own output at the commit named
in fingerprint.json, and they are renewed deliberately (``tests/fingerprint.py --update``, with
a note in the commit saying why) when the physics changes. They hold for one build of the stack
and one CPU model: elsewhere the test skips and says so, since another build may round
differently without any change of this code."""
import json
import shutil

import pytest

import fingerprint

EXPECTED = json.load(open(fingerprint.EXPECTED))


def same_build():
    here = fingerprint.environment()
    if here != EXPECTED["environment"]:
        pytest.skip(f"fingerprint.json was made with {EXPECTED['environment']}, this is {here}: "
                    "the hashes hold for that build only (renew them with tests/fingerprint.py "
                    "--update at a commit whose results you trust)")


@pytest.mark.parametrize("name", list(fingerprint.RUNS))
def test_serial_fingerprint(name, tmp_path):
    same_build()
    assert fingerprint.RUNS[name] == EXPECTED["runs"][name], "the run's arguments changed"
    got = fingerprint.run_one(name, 1, str(tmp_path))
    assert got == EXPECTED["hashes"][f"{name}@1"], (
        f"{name}: the results changed bit for bit (see tests/fingerprint.py)")


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="mpirun not found")
@pytest.mark.parametrize("name", list(fingerprint.RUNS))
def test_two_rank_fingerprint(name, tmp_path):
    same_build()
    got = fingerprint.run_one(name, 2, str(tmp_path))
    assert got == EXPECTED["hashes"][f"{name}@2"], (
        f"{name} on 2 ranks: the results changed bit for bit (see tests/fingerprint.py)")
