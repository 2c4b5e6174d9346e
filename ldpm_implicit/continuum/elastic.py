"""The elastic continuum beside a lattice zone, assembled with scikit-fem and condensed onto
the lattice's DOFs.

Linear triangles (P1), plane stress by default (the lattice's apparent E and nu of a plane
specimen of unit thickness are plane constants: plane stress with them gives back its
uniaxial response exactly), plane strain as the option for constants of the 3D material.

**Coupling by shared nodes.** The continuum ends on the polyline through the centres of
the zone's edge cells, and its nodes there are those centres (continuum/mesh.py): their
(u, v) is the cell's, its rotation stays the lattice's. The edge cells' facets to each other
are cut at that polyline (mesh.trim_chain), so the two regions neither overlap nor leave a
gap; there is no multiplier and no penalty to choose, and the coupled matrix is as well
conditioned as its parts. Tried and measured first (tests/test_continuum.py's beam): nodes
on the cut face moving with their rigid cells left the half cell between a centre and the
face without strain, and a D = 93 mm beam's P/CMOD came out 5.6 % too stiff; the centres
without the trim counted the strip twice, 3.7 % too much stress in a uniaxial half.

**Static condensation.** The continuum takes no load but through those nodes and its
supports (nodes tied to a platen's rigid motion), and it is linear: its other nodes are
eliminated once, K_c = T^T (K_II - K_IE K_EE^-1 K_EI) T on the lattice's DOFs, exact at every
step, so every step scheme, control and output sees the lattice's own DOF layout. Its cost
is a dense block on the shared nodes (the interface's length squared); its field is
recovered from q for the outputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .mesh import RegionMesh, signed_area2

PLANES = ("stress", "strain")


@dataclass(frozen=True)
class ElasticConstants:
    """Young's modulus ``E`` (MPa), Poisson's ratio ``nu``, and ``plane``: "stress" or
    "strain"."""

    E: float
    nu: float
    plane: str = "stress"

    def __post_init__(self):
        if not (self.E > 0 and np.isfinite(self.E)):
            raise ValueError(f"E = {self.E}: must be > 0 (MPa)")
        hi = 1.0 if self.plane == "stress" else 0.5
        if not -1.0 < self.nu < hi:
            raise ValueError(f"nu = {self.nu}: must be in (-1, {hi:g}) for plane "
                             f"{self.plane}")
        if self.plane not in PLANES:
            raise ValueError(f"plane = {self.plane!r}: one of {PLANES}")

    def lame(self) -> tuple[float, float]:
        """(lambda, mu) of the plane problem (MPa): plane stress's lambda* = E nu/(1-nu^2)."""
        E, nu = self.E, self.nu
        mu = E / (2.0 * (1.0 + nu))
        if self.plane == "stress":
            return E * nu / (1.0 - nu**2), mu
        return E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)), mu

    def matrix(self) -> np.ndarray:
        """C (3 x 3, MPa) of sigma = C (eps_xx, eps_yy, gamma_xy)."""
        lam, mu = self.lame()
        return np.array([[lam + 2 * mu, lam, 0.0], [lam, lam + 2 * mu, 0.0], [0.0, 0.0, mu]])


def stiffness(mesh: RegionMesh, constants: ElasticConstants) -> sp.csr_matrix:
    """The region's (2n, 2n) stiffness (N/mm per mm of thickness), DOFs (u, v) of node k at
    2k, 2k + 1 (scikit-fem's vector P1 ordering, checked)."""
    from skfem import Basis, ElementTriP1, ElementVector, MeshTri, asm
    from skfem.models.elasticity import linear_elasticity

    basis = Basis(MeshTri(mesh.points.T.copy(), mesh.triangles.T.copy()),
                  ElementVector(ElementTriP1()))
    if not np.array_equal(basis.nodal_dofs, np.arange(2 * mesh.n_nodes).reshape(-1, 2).T):
        raise AssertionError("scikit-fem's vector P1 DOFs are not (u, v) per node")
    return asm(linear_elasticity(*constants.lame()), basis).tocsr()


@dataclass(frozen=True)
class Tie:
    """How a continuum node DOF follows the lattice: row ``dof`` of the region, equal to
    sum_k weight_k q[lattice_k]."""

    dof: int
    lattice: tuple[int, ...]
    weight: tuple[float, ...]


def ties(mesh: RegionMesh, centres: np.ndarray) -> list[Tie]:
    """A node shared with a body (a cell, or a bearing's body; centres: mm) moves with it:
    u = u_c - theta_c (y - y_c), v = v_c + theta_c (x - x_c) (at the centre: its (u, v))."""
    out = []
    for k in np.flatnonzero(mesh.cell >= 0):
        c = int(mesh.cell[k])
        dx, dy = mesh.points[k] - centres[c]
        out += [Tie(2 * k, (3 * c, 3 * c + 2), (1.0, float(-dy))),
                Tie(2 * k + 1, (3 * c + 1, 3 * c + 2), (1.0, float(dx)))]
    return out


def platen_ties(mesh: RegionMesh, n_cells: int, reference_x: float, bottom: bool,
                top: bool) -> list[Tie]:
    """The continuum's own nodes on the bottom (top) face held in v by the bottom (top)
    platen, v_P + theta_P (x - reference_x), free to slide: a frictionless platen along
    the whole face (a bearing strip is another thing: region.bearing_bodies)."""
    out = []
    for face, on, platen in ((mesh.bottom, bottom, 3 * n_cells),
                             (mesh.top, top, 3 * (n_cells + 1))):
        if not on:
            continue
        for k in np.flatnonzero(face & (mesh.cell < 0)):
            arm = float(mesh.points[k, 0] - reference_x)
            out.append(Tie(2 * int(k) + 1, (platen + 1, platen + 2), (1.0, arm)))
    return out


@dataclass(frozen=True)
class CondensedSide:
    """One side's continuum: u = W q_u, and at its own DOFs ``own`` u_own = -X q_u (mm),
    for the lattice's DOFs ``used`` (q_u = q[used]); W (2n x used) the tied part,
    X = K_oo^-1 (K W)_o."""

    mesh: RegionMesh
    used: np.ndarray
    W: sp.csr_matrix
    own: np.ndarray
    X: np.ndarray

    def displacements(self, q: np.ndarray) -> np.ndarray:
        """(n_nodes, 2) mm: the continuum's displacement for the lattice's q."""
        qu = q[self.used]
        u = self.W @ qu
        u[self.own] = -(self.X @ qu)
        return u.reshape(-1, 2)


def condense(mesh: RegionMesh, constants: ElasticConstants, tie_list: list[Tie],
             n_dofs: int) -> tuple[sp.csr_matrix, CondensedSide]:
    """The side's stiffness condensed onto the lattice's ``n_dofs`` (sparse, n_dofs^2,
    K_c = W^T K W - (K W)_o^T X: its energy minimised over its own DOFs o, those not tied)
    and what recovers its field."""
    K = stiffness(mesh, constants)
    n = K.shape[0]
    rows = [t.dof for t in tie_list for _ in t.lattice]
    cols = [c for t in tie_list for c in t.lattice]
    vals = [w for t in tie_list for w in t.weight]
    tied = np.unique(rows)
    if len(tied) != len(tie_list):
        raise ValueError("continuum: a node DOF tied twice")
    used, col = np.unique(cols, return_inverse=True)
    W = sp.csr_matrix((vals, (rows, col)), shape=(n, len(used)))
    own = np.setdiff1d(np.arange(n), tied)
    KW = (K @ W).toarray()                         # (n, used): few columns
    K_oo = K[own][:, own].tocsc()
    K_oo.eliminate_zeros()       # (the P1 assembly's exact zeros: not in the factorization)
    X = spla.splu(K_oo).solve(KW[own])
    S = W.T @ KW - KW[own].T @ X
    S = 0.5 * (S + S.T)              # (symmetric to rounding)
    P = sp.csr_matrix((np.ones(len(used)), (used, np.arange(len(used)))),
                      shape=(n_dofs, len(used)))
    Kc = (P @ sp.csr_matrix(S) @ P.T).tocsr()
    Kc.sum_duplicates()
    Kc.sort_indices()
    return Kc, CondensedSide(mesh, used, W, own, X)


def _shape_derivatives(mesh: RegionMesh) -> tuple[np.ndarray, np.ndarray]:
    """(t, 3) d(N_k)/dx and d(N_k)/dy of each P1 triangle's three shape functions."""
    p = mesh.points[mesh.triangles]                    # (t, 3, 2)
    x, y = p[:, :, 0], p[:, :, 1]
    area2 = signed_area2(mesh.points, mesh.triangles)
    b = np.stack([y[:, 1] - y[:, 2], y[:, 2] - y[:, 0], y[:, 0] - y[:, 1]], axis=1) / area2[:, None]
    c = np.stack([x[:, 2] - x[:, 1], x[:, 0] - x[:, 2], x[:, 1] - x[:, 0]], axis=1) / area2[:, None]
    return b, c


def element_strains(mesh: RegionMesh, u: np.ndarray) -> np.ndarray:
    """(t, 3) (eps_xx, eps_yy, gamma_xy) of each P1 triangle for nodal displacements u
    (n_nodes, 2)."""
    b, c = _shape_derivatives(mesh)
    d = u[mesh.triangles]
    exx = np.sum(b * d[:, :, 0], axis=1)
    eyy = np.sum(c * d[:, :, 1], axis=1)
    gxy = np.sum(c * d[:, :, 0] + b * d[:, :, 1], axis=1)
    return np.column_stack([exx, eyy, gxy])


def element_gradients(mesh: RegionMesh, u: np.ndarray) -> np.ndarray:
    """(t, 2, 2) [[du/dx, du/dy], [dv/dx, dv/dy]] of each P1 triangle for nodal
    displacements u (n_nodes, 2)."""
    b, c = _shape_derivatives(mesh)
    d = u[mesh.triangles]
    return np.stack([np.stack([np.sum(b * d[:, :, k], axis=1), np.sum(c * d[:, :, k], axis=1)],
                              axis=1) for k in (0, 1)], axis=1)


def principal_max(sigma: np.ndarray) -> np.ndarray:
    """(t,) the largest principal stress of (sxx, syy, sxy) rows."""
    c = 0.5 * (sigma[:, 0] + sigma[:, 1])
    r = np.hypot(0.5 * (sigma[:, 0] - sigma[:, 1]), sigma[:, 2])
    return c + r


def averaging_matrix(mesh: RegionMesh, radius: float) -> sp.csr_matrix:
    """(t, t): row e averages element values over the elements whose centroids lie within
    ``radius`` (mm) of e's, area-weighted (the stress measure of the zone: below the
    aggregate's size one element's stress means nothing, and it is singular at a notch's
    tip or a shared node)."""
    from scipy.spatial import cKDTree

    centroid = mesh.points[mesh.triangles].mean(axis=1)
    area = triangle_areas(mesh)
    pairs = cKDTree(centroid).query_pairs(radius, output_type="ndarray")
    i = np.concatenate([pairs[:, 0], pairs[:, 1], np.arange(len(area))])
    j = np.concatenate([pairs[:, 1], pairs[:, 0], np.arange(len(area))])
    A = sp.csr_matrix((area[j], (i, j)), shape=(len(area),) * 2)
    return sp.diags(1.0 / np.asarray(A.sum(axis=1)).ravel()) @ A


def triangle_areas(mesh: RegionMesh) -> np.ndarray:
    return 0.5 * np.abs(signed_area2(mesh.points, mesh.triangles))
