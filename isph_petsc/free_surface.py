"""Free-surface identification strategies (swappable; isph_r_method.md 4).

A strategy is called with the particles at the positions of the pressure solve, their CSR
neighbour lists and summation density, and returns the boolean free-surface mask of the fluid
particles (p = 0 Dirichlet rows). ``STRATEGIES`` maps the ``--free-surface`` choice to a class:
  mixed    (default) density test plus auxiliary functions (position divergence, neighbour
           asymmetry) to pick candidates, an empty-umbrella test to confirm, splash particles
           always free: robust on jittered and sloped surfaces and in the flow's interior
  density  rho*/rho0 < threshold alone (the classical ISPH test, for comparison)
  fixed    keep the flags the case set at t = 0 (still water: the seed's top row)
Every strategy is followed by the pressure system's check that each connected block has a
Dirichlet row (pressure_system.assemble_pressure_system pins otherwise).
"""
from dataclasses import dataclass

import numpy as np

from .kernels.free_surface import mixed_detector, surface_functions
from .kernels.sph import KERNEL_IDS
from .particles import FLUID


@dataclass
class MixedDetector:
    """The default strategy ``mixed`` (module docstring; kernels/free_surface.py): candidates
    by density or the auxiliary functions, confirmed by an empty umbrella; splash and dispersed
    particles always free. last_candidates: the candidates of the last call."""
    density_ratio: float = 0.97   # rho*/rho0 below this makes a candidate (MPS practice 0.97)
    min_div_r: float = 1.5        # position divergence below this makes a candidate (Lee 2008)
    max_asym: float = 0.23        # neighbour asymmetry above this makes a candidate (MLPG_R code)
    min_neighbours: int = 4       # fewer fluid neighbours within 2h: splash, always free
    dispersed_ratio: float = 0.85  # rho*/rho0 below this: a dispersed cloud, always free
    # (interior minimum of a 20 %-jittered block: 0.867; calibrated by test_free_surface)
    scan_factor: float = 1.0      # umbrella radius / h
    changes: bool = True          # re-detected every step
    last_candidates: int = 0

    def __call__(self, particles, nbr, rho, rho0, h, kernel):
        """The free-surface mask of ``particles`` with CSR neighbour lists nbr = (indptr,
        indices), summation density rho [kg/m^3], rest density rho0 [kg/m^3], smoothing length
        h [m] and kernel name."""
        n = len(particles)
        div_r = np.zeros(n)
        asym = np.zeros(n)
        normal = np.zeros((n, 2))
        count = np.zeros(n, np.int64)
        kernel_id = KERNEL_IDS[kernel]
        surface_functions(particles.x, particles.kind, particles.vol, nbr[0], nbr[1], h,
                          kernel_id, div_r, asym, normal, count)
        surface = np.zeros(n, bool)
        self.last_candidates = mixed_detector(
            particles.x, particles.kind, rho / rho0, div_r, asym, normal, count, nbr[0], nbr[1],
            self.density_ratio, self.min_div_r, self.max_asym, self.min_neighbours, self.dispersed_ratio,
            self.scan_factor * h, surface)
        return surface


@dataclass
class DensityDetector:
    """The strategy ``density``: a fluid particle is free where rho*/rho0 < density_ratio."""
    density_ratio: float = 0.97
    changes: bool = True

    def __call__(self, particles, nbr, rho, rho0, h, kernel):
        """The free-surface mask (arguments as MixedDetector's)."""
        return (particles.kind == FLUID) & (rho / rho0 < self.density_ratio)


@dataclass
class FixedFlags:
    """The strategy ``fixed``: the flags the case set at t = 0, never re-detected."""
    changes: bool = False

    def __call__(self, particles, nbr, rho, rho0, h, kernel):
        """A copy of the particles' own free-surface flags (arguments as MixedDetector's)."""
        return particles.free_surface.copy()


STRATEGIES = {"mixed": MixedDetector, "density": DensityDetector, "fixed": FixedFlags}


def make_detector(name):
    """A new detector of the strategy ``name`` (a key of STRATEGIES) with its defaults."""
    return STRATEGIES[name]()
