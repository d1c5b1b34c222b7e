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
    t_end: float = 0.0                         # simulated time [s]
    free_surface: str = "mixed"                # detector (free_surface.STRATEGIES)
    fixed_dt: Optional[float] = None           # constant time step [s]; None = adaptive
    courant: float = 0.5                       # dt <= courant dx / |u|max when adaptive
    gradient: str = "corrected"                # pressure gradient: corrected | mls
    free_slip: bool = True                     # walls lend the fluid's tangential u* to the source
    clamp_negative_pressure: bool = False      # p < 0 -> 0 in the correction step
    shifting: float = 0.0                      # Lind et al. coefficient A; 0 = no shifting
    # moving walls: [(mask over global ids of the group's wall and dummy particles, law)], each
    # law a motion.* object with state(t) -> (X, U, A); None or [] = fixed walls
    wall_motion: Optional[list] = None
    # a moving wall corner that slides over fixed walls (a piston over the bed): (corner gid,
    # mask over gids of the fixed wall and dummy particles it may pass). Those it has passed
    # (x < x_corner + dx/2) become dummies of the corner (stepper.Stepper.sweep)
    sweep: Optional[tuple] = None
    # extra body force per unit mass f(t) -> (ax, ay) [m/s^2], added to gravity (a tank frame)
    body_force: Optional[Callable] = None
    snapshot_every: Optional[float] = None     # simulated time between snapshots [s]
    time_scale: float = 1.0                    # sqrt(L/g) of the case, for dimensionless output
    domain: Optional[tuple] = None             # (xmin, xmax, ymin, ymax): fluid leaving is removed
    # probes: name -> f(ProbeContext) -> float, sampled after every pressure solve (/probes/<name>)
    probes: Dict[str, Callable] = field(default_factory=dict)
    # metrics: f(particles, probe history) -> {name: value}, the case's checks, in the summary
    metrics: Optional[Callable] = None
    info: dict = field(default_factory=dict)   # extra case facts for /meta and the summary
    # messages for the user from the case's build, one line each, "warning: ..." (e.g. a length
    # filled with the nearest whole number of spacings, geometry.lattice_fill); the runner's
    # build_scene prints each once on rank 0 (stderr) and keeps them as info["geometry_warnings"]
    warnings: list = field(default_factory=list)
