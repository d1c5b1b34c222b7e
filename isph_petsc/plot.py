"""`isph-petsc plot`: PNG figures from an output file alone (matplotlib, headless).

Every file gets the pressure field of its last state (figures.pressure_field); then the case's
own figures, found by the case's name in isph_petsc.validation (its module's FIGURES), or the
probe histories (figures.probe_histories) for a case without one; and the energy budget
from /steps (figures.energy_budget)."""
import os

import h5py

from . import validation
from .config import ConfigError
from .figures import FigureRun, energy_budget, pressure_field, probe_histories


def case_figures(case):
    """The figure functions for an output file of the case called ``case``, in order, each
    f(figures.FigureRun) -> [paths]: validation.<case>.FIGURES, else (probe_histories,)."""
    try:
        return validation.load(case).FIGURES
    except KeyError:
        return (probe_histories,)


def plot_file(path, out_dir=None):
    """Writes the figures of the HDF5 output ``path`` into ``out_dir`` (default: beside the
    file), each named after the file (stem_NAME.png), and returns their paths: the particles
    of the last state coloured by pressure, then the case's figures (case_figures), then the
    energy budget (figures.energy_budget)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    out_dir = out_dir or os.path.dirname(os.path.abspath(path))
    os.makedirs(out_dir, exist_ok=True)
    stem = os.path.splitext(os.path.basename(path))[0]
    with h5py.File(path, "r") as f:
        if "particles" not in f:
            raise ConfigError("no /particles group: not an isph_petsc output file")
        run = FigureRun(f, plt, out_dir, stem)
        files = pressure_field(run)
        for draw in case_figures(run.case):
            files += draw(run)
        files += energy_budget(run)
    return files
