"""Wall motion laws: displacement, velocity and acceleration of a rigid wall group at time t
(isph_r_method.md 6). Each law is a small object with ``state(t) -> (X, U, A)``, vectors in m,
m/s and m/s^2 relative to the group's initial position. The stepper moves the group's wall and
dummy particles rigidly by X and gives the Neumann condition U (seed Eq. 22, u* - U).

  Fixed                      no motion
  Sway(a0, period)           X = a0 (1 - cos(Omega t)) along ``direction`` (seed 6.2 sloshing)
  GoringPiston(a, d, g)      the first-order solitary-wave piston (Goring 1978), the seed's
                             Eq. (24) rebuilt: x = sqrt(4ad/3) {tanh[k(ct - x - lambda)] +
                             tanh(k lambda)}, solved by Newton's method warm-started from the
                             previous call
"""
import math

import numpy as np


class Fixed:
    """A wall that does not move: X = U = A = 0 at every time."""

    def state(self, t):
        """(X [m], U [m/s], A [m/s^2]) at time t [s]: all zero."""
        z = np.zeros(2)
        return z, z.copy(), z.copy()


class Sway:
    """Harmonic sway from rest: X = a0 (1 - cos(Omega t)), U = a0 Omega sin(Omega t),
    A = a0 Omega^2 cos(Omega t), Omega = 2 pi / period."""

    def __init__(self, a0, period, direction=(1.0, 0.0)):
        if period <= 0:
            raise ValueError(f"sway period {period} s: must be > 0")
        self.a0, self.omega = float(a0), 2.0 * math.pi / float(period)
        d = np.asarray(direction, float)
        self.e = d / np.linalg.norm(d)

    def state(self, t):
        """(X [m], U [m/s], A [m/s^2]) of the sway at time t [s], along the unit direction e."""
        w, a0 = self.omega, self.a0
        return (a0 * (1.0 - math.cos(w * t)) * self.e, a0 * w * math.sin(w * t) * self.e,
                a0 * w * w * math.cos(w * t) * self.e)


class GoringPiston:
    """Piston that generates a solitary wave of amplitude a in water of depth d (Goring 1978):
    paddle velocity U = c eta / (d + eta) with eta = a sech^2(k (c t - x_p - lambda)),
    k = sqrt(3a / (4 d^3)), c = sqrt(g (d + a)). Integrated exactly, x_p solves
    x = sqrt(4ad/3) {tanh[k(ct - x - lambda)] + tanh(k lambda)}; lambda = 3.8/k by default, so
    tanh(k lambda) = 0.999 and the piston starts from rest. Stroke 2 sqrt(4ad/3)."""

    def __init__(self, a, d, g=9.81, lam=None, direction=(1.0, 0.0)):
        if not (a > 0 and d > 0):
            raise ValueError(f"solitary wave a = {a} m, d = {d} m: both must be > 0")
        self.a, self.d, self.g = float(a), float(d), float(g)
        self.k = math.sqrt(3.0 * a / (4.0 * d ** 3))
        self.c = math.sqrt(g * (d + a))
        self.lam = 3.8 / self.k if lam is None else float(lam)
        self.half_stroke = math.sqrt(4.0 * a * d / 3.0)
        self.stroke = 2.0 * self.half_stroke
        self.u_max = self.c * a / (d + a)
        e = np.asarray(direction, float)
        self.e = e / np.linalg.norm(e)
        self._x = 0.0          # warm start: the last position found

    def position(self, t, tol=1e-13, max_iter=50):
        """x_p(t) by Newton's method on g(x) = x - S/2 {tanh[k(ct - x - lambda)] + tanh(k lambda)}
        (g' = 1 + (a/d) sech^2 >= 1, so it converges in a few steps from the last solution)."""
        k, c, lam, s = self.k, self.c, self.lam, self.half_stroke
        x = self._x
        for _ in range(max_iter):
            th = k * (c * t - x - lam)
            tanh = math.tanh(th)
            gx = x - s * (tanh + math.tanh(k * lam))
            dg = 1.0 + s * k * (1.0 - tanh * tanh)
            step = gx / dg
            x -= step
            if abs(step) < tol * max(1.0, abs(x)):
                break
        else:
            raise RuntimeError(f"Goring piston: Newton did not converge at t = {t} s")
        self._x = x
        return x

    def warm_state(self):
        """What a checkpoint keeps of this law (the Newton warm start, so that a restarted run
        finds the same positions to the last bit)."""
        return self._x

    def set_warm_state(self, value):
        """Restores the Newton warm start ``warm_state`` returned (the piston position [m])."""
        self._x = float(value)

    def state(self, t):
        """(X [m], U [m/s], A [m/s^2]) of the piston at time t [s], along the unit direction e:
        X = x_p(t) (``position``, which warm-starts the next call from it), the paddle velocity
        U = c eta / (d + eta) and its time derivative."""
        x = self.position(t)
        th = self.k * (self.c * t - x - self.lam)
        sech2 = 1.0 / math.cosh(th) ** 2
        eta = self.a * sech2
        u = self.c * eta / (self.d + eta)
        deta = -2.0 * self.a * self.k * sech2 * math.tanh(th) * (self.c - u)
        acc = self.c * self.d / (self.d + eta) ** 2 * deta
        return x * self.e, u * self.e, acc * self.e
