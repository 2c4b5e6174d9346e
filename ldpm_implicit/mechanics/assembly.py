"""Assembly of the internal force and the tangent into PETSc (serial or MPI).

The computational points are split among the ranks in contiguous blocks; each rank evaluates
its own points and adds their contributions, off-rank rows included: PETSc sums them at
assembly (``setValuesIJV`` with a row map, ``Vec.setValues`` with ADD). The sparsity pattern of
the free-DOF matrix is computed once from all points (every rank holds the lattice), so the
matrix is preallocated exactly and each iteration only refreshes values (``zeroEntries`` keeps
the pattern; on one rank the matrix lives on this object's CSR arrays, written in place).
Prescribed DOFs are eliminated: the matrix is the free-free block, and their
reactions are the internal force at those DOFs. A constant matrix ``extra`` on the DOFs (an
elastic continuum condensed onto them, continuum/region.py) joins the pattern and is added
to every tangent (by rank 0 under MPI, so that it is summed once).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .kinematics import Kinematics


def _petsc():
    from petsc4py import PETSc

    return PETSc


class Assembler:
    """PETSc assembly for a Kinematics with the DOFs ``prescribed`` eliminated, and a
    constant (n_dofs, n_dofs) matrix ``extra`` added to every tangent (None: none)."""

    def __init__(self, kin: Kinematics, prescribed: np.ndarray, comm=None,
                 extra: sp.spmatrix | None = None):
        PETSc = _petsc()
        self.comm = comm or PETSc.COMM_WORLD
        self.kin = kin
        self.rank, self.size = self.comm.getRank(), self.comm.getSize()
        n = kin.n_dofs
        self.prescribed = np.unique(np.asarray(prescribed, dtype=np.int64))
        is_free = np.ones(n, bool)
        is_free[self.prescribed] = False
        self.free = np.flatnonzero(is_free)
        self.free_index = np.full(n, -1, dtype=np.int64)
        self.free_index[self.free] = np.arange(len(self.free))
        P = kin.n_points
        bounds = np.linspace(0, P, self.size + 1).astype(np.int64)
        self.points = np.arange(bounds[self.rank], bounds[self.rank + 1])

        # the extra matrix's free-free entries (unique: a summed CSR's)
        ex_r = ex_c = np.zeros(0, dtype=np.int64)
        ex_v = np.zeros(0)
        if extra is not None:
            coo = sp.csr_matrix(extra).tocoo()
            r, c = self.free_index[coo.row], self.free_index[coo.col]
            on = (r >= 0) & (c >= 0)
            ex_r, ex_c, ex_v = r[on], c[on], coo.data[on]
        # global pattern of the free-free block (from all points)
        rows_all, cols_all, _ = self._coo(np.arange(P))
        rows_all, cols_all = np.concatenate([rows_all, ex_r]), np.concatenate([cols_all, ex_c])
        pattern = sp.csr_matrix((np.ones(len(rows_all)), (rows_all, cols_all)),
                                shape=(len(self.free),) * 2)
        pattern.sum_duplicates()
        pattern.sort_indices()
        nf = len(self.free)
        # one rank: the matrix is built on this object's own CSR arrays, and a tangent is
        # written into them in place (setValuesIJV was 0.3 of the 0.7 ms of an assembly on a
        # paper specimen)
        self._values = None
        if self.size == 1:
            self._values = np.zeros(pattern.nnz)
            self._csr = (pattern.indptr.astype(PETSc.IntType),
                         pattern.indices.astype(PETSc.IntType), self._values)
            self.A = PETSc.Mat().createAIJWithArrays((nf, nf), self._csr, comm=self.comm)
            self.A.assemble()
        else:
            self.A = PETSc.Mat().create(comm=self.comm)
            self.A.setSizes(((PETSc.DECIDE, nf), (PETSc.DECIDE, nf)))
            self.A.setType(PETSc.Mat.Type.AIJ)
            self.A.setUp()
        r0, r1 = self.A.getOwnershipRange()
        self.row_range = (r0, r1)
        if self.size > 1:
            own = pattern[r0:r1]
            self.A.setPreallocationCSR((own.indptr.astype(PETSc.IntType),
                                        own.indices.astype(PETSc.IntType)))
        self.A.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, True)

        # this rank's contributions: the CSR slot of each COO entry, computed once
        rows, cols, self._keep = self._coo(self.points)
        n_own = len(rows)
        if self.rank != 0:
            ex_r, ex_c, ex_v = ex_r[:0], ex_c[:0], ex_v[:0]
        rows, cols = np.concatenate([rows, ex_r]), np.concatenate([cols, ex_c])
        uniq, slot = np.unique(rows * nf + cols, return_inverse=True)
        slot = slot.ravel()
        self._extra_slot, self._extra_values = slot[n_own:], ex_v
        slot = slot[:n_own]
        urows = uniq // nf
        touched, counts = np.unique(urows, return_counts=True)
        self._rowmap = touched.astype(PETSc.IntType)
        self._indptr = np.concatenate([[0], np.cumsum(counts)]).astype(PETSc.IntType)
        self._indices = (uniq % nf).astype(PETSc.IntType)
        # entries of prescribed rows/columns go to one extra slot that is dropped
        self._nslots = len(uniq)
        full = np.full(len(self._keep), self._nslots, dtype=np.int64)
        full[self._keep] = slot.ravel()
        self._slot = full
        if self._values is not None and self._nslots != len(self._values):
            raise AssertionError("assembly: one rank's slots are not the pattern's entries")
        # this rank's operators, gathered once
        self._B = np.ascontiguousarray(kin.B[self.points])
        self._G = np.ascontiguousarray(kin.G[kin.point_facet[self.points]])
        self._w = kin.weight[self.points]
        self._wBt = np.ascontiguousarray(self._B.transpose(0, 2, 1) * self._w[:, None, None])
        self._dofs = kin.dofs[self.points]

        self.f_global = PETSc.Vec().createMPI(n, comm=self.comm)
        self._to_all, self._f_all = PETSc.Scatter.toAll(self.f_global)
        self.x = self.A.createVecRight()
        self.b = self.A.createVecLeft()
        self._x_to_all, self._x_all = PETSc.Scatter.toAll(self.x)

    def _coo(self, points: np.ndarray):
        """Free-DOF (row, col) of the 6 x 6 block of each point; and which entries are free."""
        d = self.free_index[self.kin.dofs[points]]              # (p, 6)
        r = np.repeat(d, 6, axis=1).ravel()
        c = np.tile(d, (1, 6)).ravel()
        keep = (r >= 0) & (c >= 0)
        return r[keep], c[keep], keep

    @property
    def n_free(self) -> int:
        return len(self.free)

    def strains(self, q: np.ndarray):
        """(eps_N, eps_T, eps_V) at this rank's points: Kinematics.strains(q, points), the
        same numbers, from the operators gathered once (gathering them at every call took a
        third of its time; it runs a few times a step), in a compiled loop (kernels.py: the
        same sums in the same order, 0.02 ms against numpy's 0.36 on the paper specimen)."""
        from .kernels import strains_into

        eps = tuple(np.empty(len(self._w)) for _ in range(3))
        strains_into(self._B, self._G, self._dofs, np.ascontiguousarray(q, dtype=float), *eps)
        return eps

    # ------------------------------------------------------------------ force
    def internal_force(self, sigma_N: np.ndarray, sigma_T: np.ndarray,
                       sigma_V: np.ndarray | None = None) -> np.ndarray:
        """Full vector sum_p w_p (B_p^T (s_N, s_T) + G_f^T s_V) (all DOFs, every rank) from
        this rank's points: the internal force for stresses (s_N, s_T) (MPa), or the
        gradient of any per-point function of (eps_N, eps_T, eps_V) with those partials."""
        PETSc = _petsc()
        B, w = self._B, self._w
        if sigma_V is None:     # (compiled: the bincount's sums in its order, 10 x faster)
            from .kernels import force_into

            local = np.empty(self.kin.n_dofs)
            force_into(B, self._dofs, w, np.ascontiguousarray(sigma_N, dtype=float),
                       np.ascontiguousarray(sigma_T, dtype=float), local)
        else:
            fe = B[:, 0, :] * (w * sigma_N)[:, None] + B[:, 1, :] * (w * sigma_T)[:, None]
            fe += self._G * (w * sigma_V)[:, None]
            local = np.bincount(self._dofs.ravel(), fe.ravel(), self.kin.n_dofs)
        if self.size == 1:
            return local        # (the sum over ranks below is this, at a third of the cost)
        touched = np.flatnonzero(local)
        self.f_global.zeroEntries()
        self.f_global.setValues(touched.astype(PETSc.IntType), local[touched],
                                addv=PETSc.InsertMode.ADD_VALUES)
        self.f_global.assemble()
        self._to_all.scatter(self.f_global, self._f_all, addv=PETSc.InsertMode.INSERT_VALUES)
        return self._f_all.getArray().copy()

    # ------------------------------------------------------------------ tangent
    def tangent(self, D: np.ndarray) -> None:
        """Fill the free-free tangent from this rank's material tangents D (p, 2, 3)."""
        from .kernels import tangent_values  # (numba: imported at the first tangent)

        PETSc = _petsc()
        # K_e = w B^T (D_2x2 B + D_V G), summed into the slots (numpy took 5 x as long)
        data = tangent_values(np.ascontiguousarray(D, dtype=float), self._B, self._G,
                              self._wBt, self._slot, self._nslots)
        if self._extra_values.size:
            data[self._extra_slot] += self._extra_values
        if self._values is not None:
            # (one rank: this rank's slots are the pattern's entries in CSR order)
            state = self.A.stateGet()
            self._values[:] = data
            self.A.assemble()
            if self.A.stateGet() == state:     # so that the factorization is redone
                self.A.stateIncrease()
            return
        self.A.zeroEntries()
        self.A.setValuesIJV(self._indptr, self._indices, data, addv=PETSc.InsertMode.ADD_VALUES,
                            rowmap=self._rowmap)
        self.A.assemble()

    # ------------------------------------------------------------------ vectors
    def set_rhs(self, r_free: np.ndarray) -> None:
        r0, r1 = self.row_range
        self.b.setArray(r_free[r0:r1])

    def gather_solution(self) -> np.ndarray:
        if self.size == 1:
            return self.x.getArray().copy()
        PETSc = _petsc()
        self._x_to_all.scatter(self.x, self._x_all, addv=PETSc.InsertMode.INSERT_VALUES)
        return self._x_all.getArray().copy()

    def sum_over_ranks(self, value: float, op: str = "sum") -> float:
        """A per-rank number summed (op="min": minimised) over the ranks."""
        if self.size == 1:
            return float(value)
        PETSc = _petsc()
        v = PETSc.Vec().createMPI((1, self.size), comm=self.comm)
        v.setArray([float(value)])
        out = v.sum() if op == "sum" else v.min()[1]
        v.destroy()
        return float(out)

    def gather_points(self, values: np.ndarray) -> np.ndarray | None:
        """A per-point array of this rank's points, whole on rank 0 (None elsewhere); a
        collective call (every rank must make it). One rank: ``values`` itself."""
        if self.size == 1:
            return values
        PETSc = _petsc()
        v = PETSc.Vec().createMPI((len(values), self.kin.n_points), comm=self.comm)
        v.setArray(np.asarray(values, dtype=float))
        scatter, whole = PETSc.Scatter.toZero(v)
        scatter.scatter(v, whole, addv=PETSc.InsertMode.INSERT_VALUES)
        out = whole.getArray().copy() if self.rank == 0 else None
        for obj in (v, whole, scatter):
            obj.destroy()
        return out

    def destroy(self) -> None:
        for obj in (self.A, self.f_global, self._f_all, self.x, self.b, self._x_all,
                    self._to_all, self._x_to_all):
            obj.destroy()
