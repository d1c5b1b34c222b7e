"""isph_petsc: incompressible SPH with the Rankine-source pressure equation (ISPH_R) on PETSc."""
__version__ = "0.1.0"
