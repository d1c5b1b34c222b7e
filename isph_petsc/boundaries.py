"""Boundary conditions: the walls, how they move and what they put into the pressure equation.

Particle kinds (particles.FLUID, WALL, DUMMY): a solid boundary is one row of WALL particles on
its surface, which carry the pressure unknowns of its Neumann rows, and layers of DUMMY
particles outside, which are not unknowns but images of a parent wall particle, eliminated as
p_d = p_parent + offset_d . G_parent (kernels/walls.py; isph_r_method.md 3).

  WallGroup        a rigid group of wall and dummy particles with its motion law (motion.*):
                   where it is and how fast it moves at t (``place``); its Neumann data follow
                   from that velocity
  SweepingCorner   a moving corner (a piston's foot) sliding over fixed walls: the fixed
                   particles it passed become its dummies
  boundary_data    the right-hand sides of the walls' Neumann rows and the dummies'
                   elimination values, for the pressure system

A new boundary type (an inflow, a moving body) goes here: a class with the group's particles
(a mask over global ids) and ``place(particles, local_mask, x_start, t, wall_vel)``, listed in
the scene's ``wall_groups``; the stage move_walls places every group, the pressure system takes
its Neumann data from the velocity it gives. A boundary that needs its own rows (a prescribed
pressure, an inflow velocity) adds a row kind in kernels/rankine.py. docs/extending.md has a
worked example.
"""
from dataclasses import dataclass
from typing import Any

import numpy as np

from .kernels.walls import dummy_values, neumann_rhs
from .particles import DUMMY, WALL


@dataclass
class WallGroup:
    """A rigid group of wall and dummy particles moving with ``law`` (motion.Fixed, Sway,
    GoringPiston or any object with ``state(t) -> (X [m], U [m/s], A [m/s^2])`` relative to the
    group's start). ``mask``: over global ids, True for the group's particles."""
    mask: np.ndarray
    law: Any
    name: str = "walls"

    def local_mask(self, particles, fluid):
        """The group's particles among ``particles`` (by global id; fluid never)."""
        return np.asarray(self.mask, bool)[particles.gid] & ~fluid

    def place(self, particles, local_mask, x_start, t, wall_vel):
        """Moves the group's particles to their position at time ``t`` [s] (rigidly, from
        ``x_start`` [m]) and writes their velocity U(t) [m/s] into ``wall_vel``."""
        shift, velocity, _ = self.law.state(t)
        particles.x[local_mask] = x_start[local_mask] + shift
        wall_vel[local_mask] = velocity

    def warm_state(self):
        """The law's warm-start state (a checkpoint saves it), or None."""
        return self.law.warm_state() if hasattr(self.law, "warm_state") else None

    def set_warm_state(self, value):
        """Restores the law's warm-start state saved by ``warm_state``."""
        if value is not None:
            self.law.set_warm_state(value)


@dataclass
class SweepingCorner:
    """A moving wall corner (a piston's foot on the bed) that slides over fixed walls:
    ``corner_gid`` is its global id, ``passable`` a mask over global ids of the fixed wall and
    dummy particles it may pass. Those it has passed (x < x_corner + dx/2) become dummies of
    the corner, p_d = p_c + (x_d - x_c).G_c with the corner's two-face gradient, the offset
    updated as the corner moves; they never return (a piston stroke is one-way). Without this,
    bed particles behind the piston keep Neumann rows coupled to the fluid through the piston
    and the corner pressure blows up (measured: 96 kPa against 2.5 kPa hydrostatic at t = 0.32
    s)."""
    corner_gid: int
    passable: np.ndarray

    def local_mask(self, particles, fluid):
        """The passable particles among ``particles`` (by global id; fluid never)."""
        return np.asarray(self.passable, bool)[particles.gid] & ~fluid

    def sweep(self, particles, sweepable, plain_walls, dx):
        """Turns the ``sweepable`` particles the corner has passed into its dummies (their
        ``plain_walls`` entries cleared) and updates the offsets of those it hid before."""
        loc = np.flatnonzero(particles.gid == self.corner_gid)
        if loc.size == 0:       # the foot is neither owned nor a ghost here: nothing near it
            return
        corner = int(loc[0])
        x_corner = particles.x[corner]
        new = (sweepable & ~((particles.kind == DUMMY) & (particles.parent == corner))
               & (particles.x[:, 0] < x_corner[0] + 0.5 * dx))
        if new.any():
            particles.kind[new] = DUMMY
            particles.parent[new] = corner
            plain_walls[new] = False
        hidden = sweepable & (particles.parent == corner)
        particles.offset[hidden] = particles.x[hidden] - x_corner


def boundary_data(particles, ustar, wall_vel, rho0, dt):
    """(Neumann right-hand side [Pa/m] per particle, dummy elimination value [Pa] per
    particle): n.grad p = (rho0/dt) n.(u* - U^{n+1}) on the wall particles (seed Eq. 22) and
    p_d - p_parent = offset_d . G_parent on the dummies; zero elsewhere. ustar and wall_vel
    [m/s], rho0 [kg/m^3], dt [s]."""
    n = len(particles)
    wall_rhs = np.zeros(n)
    neumann_rhs(particles.kind == WALL, particles.normal, ustar, wall_vel, rho0, dt, wall_rhs)
    dummy_value = np.zeros(n)
    dummy_values(particles.kind == DUMMY, particles.parent, particles.offset,
                 particles.face_normals, ustar, wall_vel, rho0, dt, dummy_value)
    return wall_rhs, dummy_value
