"""The fluid's mechanical energy budget, step by step and stage by stage (issue 17).

Per unit thickness [J/m], over the fluid particles (mass m = rho0 vol):
  E = K + P,  K = sum m |u|^2 / 2,  P = -sum m g . r.
The projection step moves the fluid with the mean velocity, r^{n+1} = r^n + dt u_mid with
u_mid = (u^n + u^{n+1}) / 2, and u^{n+1} - u^n = dt (g + a_frame + nu lap u) - (dt/rho0) grad p,
so over predict and correct, exactly (to rounding):
  E_correct - E^n = dt sum m u_mid . (nu lap u)          de_viscosity  (viscous work)
                  - dt sum vol u_mid . grad p            de_pressure   (pressure work)
                  + dt sum m u_mid . a_frame             w_frame       (a tank frame's force)
                  - sum m g . dr                         de_density    (--density-term
                                                                         position's move dr)
with gravity's exchange of K and P exact (the scheme integrates a constant force exactly).
Both works are computed from the velocities: dt nu lap u = u* - u^n - dt (g + a_frame) and
(dt/rho0) grad p = u* - u^{n+1} on the fluid. The stages after correct change E directly, and
are measured as differences of E:
  de_wall_guard, de_shift   those corrections' changes
  e_removed      the energy of the fluid removed this step (carried away)
and the row's other columns:
  w_walls        the work of moving walls: -dt sum over the wall particles of
                 p^{n+1} (U^{n+1} . n) ds (n their normal, out of the fluid into the wall, so
                 -p n ds is the wall's force on the fluid; ds = sqrt(vol) their spacing)
  de_projection  K(u^{n+1}) - K(u*) at fixed positions: the kinetic change of the projection
                 alone (an exact projection of u* removes energy, apart from what moving walls
                 give), logged as the issue asks; the pressure work above is the budget's term
  e_kinetic, e_potential  after the step; de_total = E^{n+1} - E^n (the sum of the stage
                 columns and w_frame, minus e_removed; the walls' work is inside de_pressure).
In an exact incompressible projection the pressure work is the walls' work (grad p is
orthogonal to divergence-free fields, p = 0 on the surface), so de_pressure - w_walls > 0 is
energy the discrete operators create.

The budget over the run, E - E0 + E_removed - W (W = the walls' and the frame's work: what the
scheme created), is in the summary (energy_summary), as a fraction of the case's energy scale
(energy_scale).

Sums are local (owned fluid) until the step ends; one reduction over the ranks then.
"""
import numpy as np

from .particles import FLUID, WALL

STAGE_COLUMNS = ("de_viscosity", "de_pressure", "de_density", "de_wall_guard", "de_shift",
                 "e_removed")
WORK_COLUMNS = ("w_walls", "w_frame")
STATE_COLUMNS = ("e_kinetic", "e_potential", "de_total", "de_projection")
COLUMNS = STATE_COLUMNS + STAGE_COLUMNS + WORK_COLUMNS
# the stages measured by the change of E they leave (the others before correct leave the
# fluid's u^n, r^n as they are, or only move particles between ranks)
MEASURED = ("wall_guard", "shift", "remove_lost")


def energy_of(particles, mask, u, x, rho0, g):
    """(K, P) [J/m] of the particles in ``mask`` with velocities u and positions x."""
    m = rho0 * particles.vol[mask]
    v = u[mask]
    return (float(0.5 * np.dot(m, (v * v).sum(axis=1))),
            float(-np.dot(m, x[mask] @ g)))


def owned_fluid(step):
    """Mask of the step's owned fluid particles (the stepper's fluid mask, owned part)."""
    return step.state.fluid & step.particles.owned_mask()


class StepBudget:
    """One step's ledger (Stepper.advance makes one per step): ``after(stage, step)`` after
    every stage, ``finish(step)`` at the end gives the row's columns (collective)."""

    def __init__(self, step):
        particles = step.particles
        self.g = step.stepper.g
        self.rho0 = step.scene.rho0
        self.body = self.g + (step.frame_acc if step.frame_acc is not None else 0.0)
        self.start = energy_of(particles, owned_fluid(step), particles.u, particles.x,
                               self.rho0, self.g)
        self.after_correct = None
        self.works = dict.fromkeys(("de_viscosity", "de_pressure", "de_density", "w_frame",
                                    "w_walls", "de_projection"), 0.0)
        self.changes = []              # (stage name, K, P after it): correct, then MEASURED

    def after(self, stage, step):
        """Books what ``stage`` did to the fluid's mechanical energy."""
        if stage.name == "correct":
            self._correct(step)
        elif stage.name in MEASURED:
            particles = step.particles
            self.changes.append((stage.name,) + energy_of(
                particles, owned_fluid(step), particles.u, particles.x, self.rho0, self.g))

    def _correct(self, step):
        """The works of predict and correct (see the module docstring), from the velocities."""
        particles, arrays, dt = step.particles, step.arrays, step.dt
        mask = owned_fluid(step)
        m = self.rho0 * particles.vol[mask]
        u_n, u, ustar = arrays["u_n"][mask], particles.u[mask], arrays["ustar"][mask]
        mid = 0.5 * (u_n + u)

        def work(du):
            return float(np.dot(m, (mid * du).sum(axis=1)))
        w = self.works
        w["de_viscosity"] = work(ustar - u_n - dt * self.body)
        w["de_pressure"] = -work(ustar - u)
        if step.frame_acc is not None:
            w["w_frame"] = float(dt * np.dot(m, mid @ step.frame_acc))
        if "density_shift" in arrays:
            w["de_density"] = float(-np.dot(m, arrays["density_shift"][mask] @ self.g))
        w["de_projection"] = float(0.5 * np.dot(m, (u * u).sum(axis=1) - (ustar * ustar).sum(axis=1)))
        w["w_walls"] = self.wall_work(step)
        self.changes.append(("correct",) + energy_of(particles, mask, particles.u, particles.x,
                                                     self.rho0, self.g))

    @staticmethod
    def wall_work(step):
        """-dt sum over the owned wall particles of p (U . n) ds [J/m] (n out of the fluid):
        the work of moving walls on the fluid in the step (zero for fixed walls)."""
        particles = step.particles
        walls = particles.kind == WALL
        walls[particles.n_owned:] = False
        if "wall_vel" not in step.arrays or not walls.any():
            return 0.0
        un = (step.arrays["wall_vel"][walls] * particles.normal[walls]).sum(axis=1)
        if not un.any():
            return 0.0
        ds = np.sqrt(particles.vol[walls])           # the wall particles' spacing [m]
        return float(-step.dt * np.dot(particles.p[walls] * un, ds))

    def finish(self, step):
        """The step's energy columns (COLUMNS), summed over the ranks (one reduction). The
        state after the last booked stage is the step's end: no later stage moves the fluid."""
        end = self.changes[-1][1:]
        names = list(self.works)
        local = np.array(list(self.start) + list(end) + [self.works[n] for n in names]
                         + [k + p for _, k, p in self.changes])
        total = step.decomp.allsum(local) if step.decomp.size > 1 else local
        row = dict.fromkeys(COLUMNS, 0.0)
        row.update({n: float(v) for n, v in zip(names, total[4:4 + len(names)])})
        e_start, e_end = float(total[0] + total[1]), float(total[2] + total[3])
        energies = total[4 + len(names):]
        before = (e_start + row["de_viscosity"] + row["de_pressure"] + row["de_density"]
                  + row["w_frame"])
        for (name, _, _), e in zip(self.changes, energies):
            if name == "remove_lost":
                row["e_removed"] = before - float(e)
            elif name != "correct":
                row["de_" + name] = float(e) - before
            before = float(e)
        row.update(e_kinetic=float(total[2]), e_potential=float(total[3]),
                   de_total=e_end - e_start)
        return row


def energy_scale(scene):
    """The energy scale [J/m] of ``scene`` and where it comes from: the case's
    info["releasable_energy"] if it gives one, else the potential energy of the fluid above
    its lowest particle. Call it on the built scene before the run moves anything (on one
    rank the stepper moves the scene's own particle set): runner.Run keeps it in /meta."""
    releasable = scene.info.get("releasable_energy")
    if releasable:
        return float(releasable), "releasable potential energy (the case's)"
    particles = scene.particles
    mask = particles.kind == FLUID
    g = np.asarray(scene.gravity, float)
    gm = float(np.linalg.norm(g))
    if gm == 0.0 or not mask.any():
        return 0.0, "none (no gravity or no fluid)"
    height = -(particles.x[mask] @ g) / gm
    return (float(scene.rho0 * gm * np.dot(particles.vol[mask], height - height.min())),
            "potential energy of the fluid above its lowest particle at t = 0")


def energy_summary(rows, scale, scale_from=""):
    """The summary's "energy" from the /steps rows: E0, the largest created energy
    E - E0 + E_removed - W over the run and at the end, per-stage totals, the work and the
    removed energy, all [J/m] and the fractions of ``scale`` (``*_rel``); the number of steps
    whose projection put energy in."""
    if not rows or "e_kinetic" not in rows[0]:
        return {}
    col = {c: np.array([r[c] for r in rows], float) for c in COLUMNS}
    e = col["e_kinetic"] + col["e_potential"]
    e0 = float(e[0] - col["de_total"][0])
    work = np.cumsum(col["w_walls"] + col["w_frame"])
    removed = np.cumsum(col["e_removed"])
    created = e - e0 + removed - work
    k = int(np.argmax(created))
    pressure_gain = col["de_pressure"] - col["w_walls"]
    rel = (lambda v: float(v / scale)) if scale > 0 else (lambda v: None)
    totals = {c: float(col[c].sum()) for c in STAGE_COLUMNS + WORK_COLUMNS + ("de_projection",)}
    return {"scale": scale, "scale_from": scale_from, "E0": e0, "E_end": float(e[-1]),
            "created_max": float(created[k]), "created_max_rel": rel(created[k]),
            "created_max_time": float(rows[k]["time"]),
            "created_end": float(created[-1]), "created_end_rel": rel(created[-1]),
            "change_end_rel": rel(e[-1] - e0),
            "work": float(work[-1]), "removed": float(removed[-1]),
            "stage_totals": totals,
            "stage_totals_rel": {c: rel(v) for c, v in totals.items()},
            # the pressure's work beyond the walls', step by step: > 0 is created by the scheme
            "pressure_gain_steps": int(np.count_nonzero(pressure_gain > 0)),
            "pressure_gain_max_rel": rel(pressure_gain.max()),
            "pressure_gain_total_rel": rel(pressure_gain[pressure_gain > 0].sum()),
            "projection_gain_steps": int(np.count_nonzero(col["de_projection"] > 0)),
            "projection_gain_max_rel": rel(col["de_projection"].max())}
