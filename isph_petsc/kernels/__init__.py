"""Pure numba kernels over arrays and CSR neighbour lists: no MPI, no PETSc, no Python objects.

Every kernel is ``@njit(cache=True)`` so the first run compiles once and later runs load the
machine code from ``__pycache__``. Hot loops allocate nothing per particle: workspaces are
allocated once per call, outside the particle loop.
"""
