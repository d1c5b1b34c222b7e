"""Figures name the run they show: every figure of `isph-petsc plot` carries a footer with the
commit and date of the run, read from the output file's /meta provenance (bench/validate.py
publishes these figures); and the plot finds each case's figures by the case's name
(isph_petsc.validation)."""
import json

import matplotlib
import pytest

matplotlib.use("Agg")
from matplotlib.figure import Figure  # noqa: E402

from isph_petsc.figures import save_figure  # noqa: E402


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


def test_every_case_finds_its_figures_and_metrics_by_name():
    """`isph-petsc plot` finds a case's figures through the validation registry by the case's
    name; a file of a case without a validation module gets the probe histories. The four
    cases of the seed each have theirs; every validation module belongs to a case."""
    from isph_petsc import validation
    from isph_petsc.cases import CASE_MODULES
    from isph_petsc.figures import probe_histories
    from isph_petsc.plot import case_figures
    seed_cases = {"still_water", "dam_break", "sloshing", "solitary_wave"}
    assert seed_cases <= set(validation.names()) <= set(CASE_MODULES)
    for name in validation.names():
        mod = validation.load(name)
        assert callable(mod.metrics) and mod.FIGURES and all(map(callable, mod.FIGURES))
        # the case's own figures, drawn by its own module (not another case's)
        own = [f for f in case_figures(name) if f.__module__ == mod.__name__]
        assert own and mod.__name__.endswith("." + name)
    assert case_figures("?") == (probe_histories,)
    with pytest.raises(KeyError):
        validation.load("no_such_case")
