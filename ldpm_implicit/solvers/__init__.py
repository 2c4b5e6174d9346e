"""Stage 5: linear solves (PETSc KSP) and the quasi-static drivers."""
