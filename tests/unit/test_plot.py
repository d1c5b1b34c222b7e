"""Figures name the run they show: every figure of `isph-petsc plot` carries a footer with the
commit and date of the run, read from the output file's /meta provenance (bench/validate.py
publishes these figures)."""
import json

import matplotlib

matplotlib.use("Agg")
from matplotlib.figure import Figure  # noqa: E402

from isph_petsc.plot import save_figure  # noqa: E402


class FakeMeta:
    attrs = {"provenance": json.dumps({"commit": "0123456789abcdef", "dirty": True,
                                       "date": "2026-12-15T20:00:00+00:00"})}


def test_a_figure_names_the_commit_and_date_of_its_run(tmp_path):
    fig = Figure()
    fig.subplots()
    save_figure(fig, tmp_path / "x.png", {"meta": FakeMeta()})
    assert (tmp_path / "x.png").stat().st_size > 0
    assert [t.get_text() for t in fig.texts] == ["isph_petsc 0123456789 (dirty) 2026-12-15"]


def test_an_output_without_provenance_gets_no_footer(tmp_path):
    class Old:
        attrs = {}
    fig = Figure()
    fig.subplots()
    save_figure(fig, tmp_path / "y.png", {"meta": Old()})
    assert fig.texts == []
