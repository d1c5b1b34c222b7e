"""Vectorised forms of the SPH kernels of isph_petsc/kernels/sph.py over arrays of distances
and separations, for the tests that check the kernels' normalisation and gradients (the package
itself evaluates the kernels pair by pair inside its numba loops)."""
import math

import numpy as np
from numba import njit

from isph_petsc.kernels.sph import kernel_dwdr, kernel_value


@njit(cache=True)
def kernel_values(kernel, r, h):
    """W(r_i, h) [1/m^2] for an array of distances r [m] (h [m])."""
    out = np.empty(r.shape[0])
    for i in range(r.shape[0]):
        out[i] = kernel_value(kernel, r[i], h)
    return out


@njit(cache=True)
def kernel_gradients(kernel, dx, h):
    """grad_i W(|x_i - x_j|) [1/m^3] for an (n, 2) array of separations dx = x_i - x_j [m]."""
    out = np.zeros((dx.shape[0], 2))
    for i in range(dx.shape[0]):
        r = math.sqrt(dx[i, 0] ** 2 + dx[i, 1] ** 2)
        if r > 0.0:
            f = kernel_dwdr(kernel, r, h) / r
            out[i, 0] = f * dx[i, 0]
            out[i, 1] = f * dx[i, 1]
    return out
