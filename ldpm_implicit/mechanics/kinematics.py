"""Rigid-cell kinematics (paper section 5, eq 13-16) and the per-facet volumetric strain (6-2).

Bodies: the N cells, then the two platens (body N = BOTTOM, N + 1 = TOP), each with DOFs
(u, v, theta) at its reference point (cell centre; platen: centre of its specimen edge).
A point x of body k moves by (eq 13)

    u = u_k - theta_k (y - y_k),   v = v_k + theta_k (x - x_k),

and at a computational point the jump is [[u]] = u_j(x) - u_i(x) (14), so
eps_N = n.[[u]] / l (15), eps_T = t.[[u]] / l (16): B (P, 2, 6) maps the DOFs of (i, j).

The volumetric strain of a facet (paper Fig. 6) uses the quadrilateral C_i P_a C_j P_b of the
two reference points and the segment ends. Each end moves with the average of its images under
cells i and j. Linearised like eq (13) (small rotations): eps_V = G q, G (F, 6), with
"paper": (A - A_0)/A_0 (36) or "mean_normal": (A - A_0)/(2 A_0), the 2D analogue of 3D LDPM's
Delta V / (3 V_0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..tessellation.lattice import BOTTOM, TOP, Lattice


@dataclass(frozen=True)
class Kinematics:
    """Linear operators of a lattice. n_bodies = cells + 2 platens; DOF 3k + c of body k.

    B: (P, 2, 6) DOFs of (i, j) -> (eps_N, eps_T); dofs: (P, 6) global DOF indices;
    weight: (P,) half-length x l_ij (mm^2 per mm thickness), so that the internal virtual work
    is sum_p weight_p (sigma_N d eps_N + sigma_T d eps_T); G: (F, 6) -> eps_V; point_facet: (P,).
    """

    B: np.ndarray
    dofs: np.ndarray
    weight: np.ndarray
    G: np.ndarray
    point_facet: np.ndarray
    n_bodies: int
    reference: np.ndarray   # (n_bodies, 2) reference points

    @property
    def n_dofs(self) -> int:
        return 3 * self.n_bodies

    @property
    def n_points(self) -> int:
        return len(self.weight)

    def strains(self, q: np.ndarray, points: np.ndarray | None = None):
        """(eps_N, eps_T, eps_V) at the computational points (all, or ``points``)."""
        p = slice(None) if points is None else points
        return point_strains(self.B[p], self.G[self.point_facet[p]], self.dofs[p], q)


def point_strains(B: np.ndarray, G: np.ndarray, dofs: np.ndarray, q: np.ndarray):
    """(eps_N, eps_T, eps_V) at points with operators B (p, 2, 6), G (p, 6) (each point's
    facet's row) and DOFs (p, 6), for the displacements q."""
    qe = q[dofs]
    return (B[:, 0] * qe).sum(1), (B[:, 1] * qe).sum(1), (G * qe).sum(1)


def body_index(lattice: Lattice, cells: np.ndarray) -> np.ndarray:
    """Cell ids with BOTTOM/TOP mapped to the platen bodies N and N + 1."""
    n = lattice.n_cells
    return np.where(cells == BOTTOM, n, np.where(cells == TOP, n + 1, cells))


def rigid_map(ref: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(P, 2, 3): DOFs (u, v, theta) of a body with reference ref -> displacement at x (13)."""
    A = np.zeros((len(x), 2, 3))
    A[:, 0, 0] = 1.0
    A[:, 1, 1] = 1.0
    A[:, 0, 2] = -(x[:, 1] - ref[:, 1])
    A[:, 1, 2] = x[:, 0] - ref[:, 0]
    return A


def build_kinematics(lattice: Lattice, volumetric: str = "paper") -> Kinematics:
    if volumetric not in ("paper", "mean_normal"):
        raise ValueError(f"volumetric = {volumetric!r}: must be 'paper' or 'mean_normal'")
    n = lattice.n_cells
    ref = np.concatenate([lattice.centres, [lattice.platen_reference()[BOTTOM],
                                            lattice.platen_reference()[TOP]]])
    bodies = body_index(lattice, lattice.facet_cells)           # (F, 2)
    pf = lattice.point_facet
    bi, bj = bodies[pf, 0], bodies[pf, 1]
    x = lattice.point_xy
    Ai, Aj = rigid_map(ref[bi], x), rigid_map(ref[bj], x)
    nt = np.stack([lattice.point_normal, lattice.point_tangent], axis=1)   # (P, 2, 2)
    lij = lattice.lij[pf]
    B = np.concatenate([-nt @ Ai, nt @ Aj], axis=2) / lij[:, None, None]
    dofs = np.concatenate([3 * bi[:, None] + np.arange(3), 3 * bj[:, None] + np.arange(3)], 1)
    weight = lattice.point_length * lij
    G = _volumetric_operator(lattice, ref, bodies) * (0.5 if volumetric == "mean_normal" else 1)
    return Kinematics(B, dofs, weight, G, pf, n + 2, ref)


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _volumetric_operator(lattice: Lattice, ref: np.ndarray, bodies: np.ndarray) -> np.ndarray:
    """G (F, 6): d[(A - A_0)/A_0] / d(q_i, q_j), linearised at the reference configuration."""
    ci = lattice.centres[lattice.facet_cells[:, 0]]
    cj = lattice.other_centre()
    F = len(ci)
    G = np.zeros((F, 6))
    area0 = np.zeros(F)
    grads = []
    for end in (0, 1):
        p = lattice.facet_ends[:, end]
        s = 0.5 * _cross(cj - ci, p - ci)            # signed area of (C_i, C_j, P)
        sign = np.where(s >= 0, 1.0, -1.0)
        area0 += np.abs(s)
        # d s = 1/2 [ (dC_j - dC_i) x (P - C_i) + (C_j - C_i) x (dP - dC_i) ]
        # with dC_i = u_i, dC_j = motion of body j at C_j, dP = average of both images
        Mi = rigid_map(ref[bodies[:, 0]], ci)        # motion of C_i (translation at centre)
        Mj = rigid_map(ref[bodies[:, 1]], cj)
        Pi = rigid_map(ref[bodies[:, 0]], p)
        Pj = rigid_map(ref[bodies[:, 1]], p)
        d = cj - ci
        r = p - ci

        def cross_left(vec, M):   # vec x (M q)  -> row (F, 3)
            return vec[:, 0, None] * M[:, 1] - vec[:, 1, None] * M[:, 0]

        def cross_right(M, vec):  # (M q) x vec
            return M[:, 0] * vec[:, 1, None] - M[:, 1] * vec[:, 0, None]

        gi = 0.5 * (-cross_right(Mi, r) + cross_left(d, 0.5 * Pi - Mi))
        gj = 0.5 * (cross_right(Mj, r) + cross_left(d, 0.5 * Pj))
        grads.append(sign[:, None] * np.concatenate([gi, gj], axis=1))
    safe = np.where(area0 > 0, area0, 1.0)
    G = (grads[0] + grads[1]) / safe[:, None]
    G[area0 <= 1e-12 * np.max(area0, initial=1.0)] = 0.0
    return G
