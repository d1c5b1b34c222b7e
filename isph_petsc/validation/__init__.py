"""The cases' validation: one module per case, named as the case, holding its metrics and its
figures against its references (data read through isph_petsc.refdata, never copied).

Each module declares
  metrics(particles, history, **facts) -> {name: value}: the case's checks for the run summary.
      The case's build binds the facts it knows (sizes, forcing, probe positions) with
      functools.partial and attaches the result as Scene.metrics, which the runner calls as
      f(particles, probe history) at the end of a run;
  FIGURES: the figure functions `isph-petsc plot` calls for an output file of the case, in
      order, each f(figures.FigureRun) -> [paths written] ([] when the file lacks what it
      draws).
A module is found by the case's name (load), so the plot needs no list of cases.
"""
import importlib
import pkgutil


def names():
    """The names of the cases that have a validation module."""
    return tuple(m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_"))


def load(name):
    """The validation module of the case called ``name``; raises KeyError if there is none."""
    if name not in names():
        raise KeyError(name)
    return importlib.import_module(f"{__name__}.{name}")
