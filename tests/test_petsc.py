"""The PETSc stack: import, AIJ assembly, a direct solve; which factor packages exist."""

import numpy as np


def test_petsc_assembles_and_solves_directly(capsys):
    from petsc4py import PETSc

    n = 50
    A = PETSc.Mat().createAIJ([n, n], nnz=3)
    for i in range(n):  # 1D Laplacian with a Dirichlet end: SPD
        A.setValue(i, i, 2.0)
        if i > 0:
            A.setValue(i, i - 1, -1.0)
        if i < n - 1:
            A.setValue(i, i + 1, -1.0)
    A.assemble()
    x_exact = np.linspace(1.0, 2.0, n)
    b = A.createVecLeft()
    A.mult(PETSc.Vec().createWithArray(x_exact), b)
    ksp = PETSc.KSP().create()
    ksp.setOperators(A)
    ksp.setType("preonly")
    ksp.getPC().setType("lu")
    x = A.createVecRight()
    ksp.solve(b, x)
    assert ksp.getConvergedReason() > 0
    assert np.allclose(x.getArray(), x_exact, rtol=1e-12, atol=1e-12)
    present = [p for p in ("mumps", "suitesparse", "superlu", "superlu_dist")
               if PETSc.Sys.hasExternalPackage(p)]
    with capsys.disabled():
        print(f"\nPETSc {'.'.join(map(str, PETSc.Sys.getVersion()))}; factor packages: "
              f"{', '.join(present) or 'none (PETSc native LU only)'}")
