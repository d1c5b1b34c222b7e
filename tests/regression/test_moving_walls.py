"""A rigidly swaying tank of still water (the moving-wall path of the stepper): the fluid stays
inside the moving walls, its volume is conserved, pressures stay finite, and, forced below
the first sloshing mode (T = 3 s against T1 = 1.18 s), its mean velocity follows the tank's."""
import dataclasses
import types

import numpy as np

from isph_petsc.cases import still_water
from isph_petsc.boundaries import WallGroup
from isph_petsc.config import resolve
from isph_petsc.motion import Sway
from isph_petsc.particles import FLUID


def swaying_case(law):
    def build(prm, numerics):
        scene = still_water.build(prm, numerics)
        tank = WallGroup(scene.particles.kind != FLUID, law)   # build order: gid = index
        return dataclasses.replace(scene, wall_groups=(tank,), free_surface="mixed")
    return types.SimpleNamespace(NAME="swaying_tank", PARAMS=still_water.PARAMS, build=build)


def test_swaying_tank(tmp_path, petsc_solver):
    import h5py
    from isph_petsc.runner import run
    law = Sway(0.01, 3.0)
    case = swaying_case(law)
    config = resolve(case, ["--ny", "12", "--t-end", "0.75", "--courant", "0.3"])
    s = run(case, config, str(tmp_path / "sway.h5"), None, quiet=True)
    assert "move_walls" in s["stages"] and s["solver"]["all_converged"]
    with h5py.File(tmp_path / "sway.h5") as f:
        for name in f["snapshots"]:
            g = f["snapshots"][name]
            x, k, p = g["position"][...], g["kind"][...], g["pressure"][...]
            X = law.state(g.attrs["time"])[0][0]
            fl = k == FLUID
            assert np.isfinite(p).all()
            # inside the moving tank walls at x = X and x = X + 1 (no particle crosses a wall)
            assert x[fl, 0].min() > X and x[fl, 0].max() < X + 1.0
            walls = k == 1
            assert abs(x[walls, 0].min() - X) < 1e-12
        assert np.all(f["probes/time"][...] >= 0)
        assert f["steps/lost_particles"][...].sum() == 0
        u = f["particles/velocity"][...][f["particles/kind"][...] == FLUID]
    # the fluid's mean velocity follows the tank's, up to the sloshing response: the forced part
    # of the first mode, r/(1 - r) = 0.18 of U with r = (T1/T)^2 = 0.155, plus the free sloshing
    # that the start from rest with A(0) = a0 Omega^2 excites, of the same order; measured 1.25 U.
    # A fluid left behind (mean 0) or pushed the wrong way fails.
    U = law.state(0.75)[1][0]                            # a quarter period: U = a0 Omega
    assert abs(u[:, 0].mean() - U) < 0.5 * law.a0 * law.omega
