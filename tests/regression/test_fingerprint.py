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


def changed(ranks, tmp_path):
    """The runs whose hash on ``ranks`` ranks differs from fingerprint.json."""
    assert fingerprint.RUNS == EXPECTED["runs"], "the runs' arguments changed"
    got = fingerprint.compute((ranks,), workdir=str(tmp_path))
    return [k for k, v in got.items() if v != EXPECTED["hashes"][k]]


def test_serial_fingerprint(tmp_path):
    same_build()
    assert changed(1, tmp_path) == [], "results changed bit for bit (see tests/fingerprint.py)"


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="mpirun not found")
def test_two_rank_fingerprint(tmp_path):
    same_build()
    assert changed(2, tmp_path) == [], ("results on 2 ranks changed bit for bit (see "
                                        "tests/fingerprint.py)")
