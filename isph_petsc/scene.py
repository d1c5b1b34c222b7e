"""What a case hands the runner: particles, physics, numerics, probes and self-checks."""
from dataclasses import dataclass, field
from typing import Callable, Dict, Optional

from .particles import ParticleSet
from .pressure_system import Numerics


@dataclass
class Scene:
    particles: ParticleSet
    dx: float                                  # nominal particle spacing [m]
    numerics: Numerics
    rho0: float = 1000.0                       # reference density [kg/m^3]
    gravity: tuple = (0.0, -9.81)              # [m/s^2]
    nu: float = 0.0                            # kinematic viscosity [m^2/s]
    gamma: float = 0.01                        # density-term weight in the mixed source
    t_end: float = 0.0
    # probes: name -> f(particles) -> float, sampled after every pressure solve (/probes/<name>)
    probes: Dict[str, Callable] = field(default_factory=dict)
    # metrics: f(particles) -> {name: value}, the case's own checks, written to the summary
    metrics: Optional[Callable] = None
    info: dict = field(default_factory=dict)   # extra case facts for /meta and the summary
