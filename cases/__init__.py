"""The cases: one small module each, with NAME, DESCRIPTION, PARAMS, DEFAULTS and
build(params, numerics) -> Scene.

Installed as the subpackage ``isph_petsc.cases`` (see pyproject.toml). Cases never loop over
time and never import mpi4py or PETSc: the runner owns both.
"""
import importlib

CASE_MODULES = ("still_water", "dam_break", "sloshing", "solitary_wave")


def load(name):
    """The case module called ``name``; raises KeyError if there is none."""
    if name not in CASE_MODULES:
        raise KeyError(name)
    return importlib.import_module(f"{__name__}.{name}")


def all_cases():
    """Every case module, in CASE_MODULES order."""
    return [load(name) for name in CASE_MODULES]
