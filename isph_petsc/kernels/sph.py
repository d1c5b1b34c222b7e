"""SPH smoothing kernels in 2-D (support radius 2h) and their gradients.

Kernel ids (ints, so they can be passed into other njit functions):
``CUBIC_SPLINE = 0`` (Monaghan's M4, normalisation 10/(7 pi h^2)) and
``WENDLAND_C2 = 1`` (7/(4 pi h^2) (1 - q/2)^4 (2q + 1)). Both vanish for q = r/h >= 2.
"""
import math

from numba import njit

CUBIC_SPLINE = 0
WENDLAND_C2 = 1
KERNEL_IDS = {"cubic": CUBIC_SPLINE, "wendland": WENDLAND_C2}
SUPPORT = 2.0  # support radius in units of h, for both kernels


@njit(cache=True, inline="always")
def kernel_value(kernel, r, h):
    """W(r, h) in 1/m^2."""
    q = r / h
    if q >= 2.0:
        return 0.0
    if kernel == CUBIC_SPLINE:
        sigma = 10.0 / (7.0 * math.pi * h * h)
        if q < 1.0:
            return sigma * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
        t = 2.0 - q
        return sigma * 0.25 * t * t * t
    sigma = 7.0 / (4.0 * math.pi * h * h)
    t = 1.0 - 0.5 * q
    return sigma * t * t * t * t * (2.0 * q + 1.0)


@njit(cache=True, inline="always")
def kernel_dwdr(kernel, r, h):
    """dW/dr (r, h) in 1/m^3; the gradient with respect to x_i is dW/dr * (x_i - x_j) / r."""
    q = r / h
    if q >= 2.0:
        return 0.0
    if kernel == CUBIC_SPLINE:
        sigma = 10.0 / (7.0 * math.pi * h * h)
        if q < 1.0:
            return sigma * (-3.0 * q + 2.25 * q * q) / h
        t = 2.0 - q
        return -sigma * 0.75 * t * t / h
    sigma = 7.0 / (4.0 * math.pi * h * h)
    t = 1.0 - 0.5 * q
    # d/dq [t^4 (2q+1)] = -2 t^3 (2q+1) + 2 t^4 = -5 q t^3
    return -sigma * 5.0 * q * t * t * t / h
