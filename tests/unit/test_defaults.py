"""One source of defaults (config.NUMERICS_DEFAULTS and RUN_DEFAULTS): a test or a benchmark
that builds ``Numerics()`` measures the discretisation a user's run gets from the command line,
a case changes a choice only where its DEFAULTS say so, and resolve() gives the values a run
uses."""
import dataclasses

import pytest

from isph_petsc.cases import all_cases
from isph_petsc.cli import case_defaults
from isph_petsc.config import (COMMON_PARAMS, NUMERICS_DEFAULTS, RUN_DEFAULTS, parse_params,
                               resolve)
from isph_petsc.scene import Scene
from isph_petsc.pressure_system import Numerics
from isph_petsc.runner import build_scene, numerics_from

# what a case may choose for itself, documented in its module and in the user guide's case table (docs/user_guide.md)
CASE_CHOICES = {"centre", "n_theta", "surface_linear", "waterline_dirichlet"}


def test_numerics_defaults_are_the_command_lines():
    num = Numerics()
    assert dataclasses.asdict(num) == NUMERICS_DEFAULTS
    for p in COMMON_PARAMS:
        if p.name in NUMERICS_DEFAULTS and p.default is not None:
            assert p.default == NUMERICS_DEFAULTS[p.name], p.name
    # the command line with nothing given is Numerics() exactly
    assert numerics_from(parse_params(COMMON_PARAMS, [], "any")) == num
    # and Scene's run settings are the command line's too
    fields = Scene.__dataclass_fields__
    for p in COMMON_PARAMS:
        if p.name in RUN_DEFAULTS:
            assert p.default == RUN_DEFAULTS[p.name] == fields[p.name].default, p.name


@pytest.mark.parametrize("case", all_cases(), ids=lambda c: c.NAME)
def test_each_case_departs_from_the_defaults_only_where_it_may(case):
    scene = build_scene(case, resolve(case))
    base = dataclasses.asdict(Numerics())
    got = dataclasses.asdict(scene.numerics)
    changed = {k for k in base if got[k] != base[k]}
    assert changed <= CASE_CHOICES, changed
    # and a choice given on the command line wins over the case's
    given = resolve(case, ["--h-factor", "1.2", "--centre", "mls", "--n-theta", "8"])
    num = build_scene(case, given).numerics
    assert (num.h_factor, num.centre, num.n_theta) == (1.2, "mls", 8)
    assert given.given == {"h_factor", "centre", "n_theta"}
    # a rule default follows the choice it depends on: the MLS centre gets 8 circle points
    num = build_scene(case, resolve(case, ["--centre", "mls"])).numerics
    assert num.n_theta == NUMERICS_DEFAULTS["n_theta"]


def test_the_command_line_offers_every_free_surface_detector():
    from isph_petsc.free_surface import STRATEGIES
    (param,) = [p for p in COMMON_PARAMS if p.name == "free_surface"]
    assert set(param.choices) == set(STRATEGIES)


def test_cases_lists_the_values_a_run_uses():
    # the choices each case documents in its module (the nodal centre and 4 circle points of
    # the violent cases, the seed's gamma 0.05 and shifting 2; still water on the defaults),
    # as `isph-petsc cases` prints them
    want = {"still_water": {"centre": "mls", "n_theta": 8, "shifting": 0.0},
            "dam_break": {"centre": "nodal", "n_theta": 4, "gamma": 0.05, "shifting": 2.0},
            "sloshing": {"centre": "nodal", "n_theta": 4, "gamma": 0.05, "shifting": 2.0,
                         "surface_mls": "linear"},
            "solitary_wave": {"centre": "nodal", "n_theta": 4}}
    for case in all_cases():
        res = case_defaults(case)
        for k, v in want.get(case.NAME, {}).items():
            assert res[k] == v, (case.NAME, k, res[k])


def test_stage_field_names_and_counts_are_checked():
    """A stage that names a field no earlier stage makes, or a count another stage makes,
    is refused when the list is built (a misspelt halo field would otherwise go unrefreshed
    and show only on several ranks)."""
    from isph_petsc.stages import STAGES, Stage, check_names

    class Misspelt(Stage):
        name = "misspelt"
        needs = ("rho_str",)

    class Twice(Stage):
        name = "twice"
        counts = ("wall_guard_moves",)

    stages = [cls() for cls in STAGES]
    check_names(stages)
    with pytest.raises(ValueError, match="rho_str"):
        check_names(stages + [Misspelt()])
    with pytest.raises(ValueError, match="wall_guard_moves"):
        check_names(stages + [Twice()])
