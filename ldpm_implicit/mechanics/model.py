"""A loaded specimen: lattice + kinematics + facet parameters + boundary conditions.

Boundary conditions (docs/theory.md): the bottom platen is fixed; the top platen moves by
``-d`` (compression) or ``+d`` (tension) along y, with u = theta = 0. Platen facets are elastic
(the specimen-platen bond does not fail). ``bonded``: they carry shear (no slip);
``frictionless``: their shear stress is zero, the edge cells slide freely along the platens,
and the horizontal position is fixed by pinning u of the cell nearest the bottom centre;
``friction``: Coulomb contact (mechanics/contact.py), pinned the same way. The lateral faces
are free. A scene may keep the platen facets only under bearing strips
(tessellation/supports.py) and make them unilateral.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .contact import PlatenContact, platen_contact
from .facet_law import FacetResponse, FacetState, TensionConstants, facet_response
from .facet_law import tension_constants as _tension_constants
from .kinematics import Kinematics, build_kinematics
from .loading import Loading
from .params import FacetParams

TANGENT_FLOOR = 1e-6


@dataclass(frozen=True)
class Model:
    kin: Kinematics
    params: FacetParams
    const: TensionConstants
    platen_point: np.ndarray       # (P,) bool
    shear_free: np.ndarray         # (P,) bool: frictionless platen points
    prescribed: np.ndarray         # DOF indices with prescribed values
    load_direction: np.ndarray     # (n_dofs,) prescribed displacement per unit load factor
    top_v_dof: int
    elastic: bool = False          # elastic-only facets (eq 22-23)
    gyration_radius: np.ndarray | None = None   # (n_cells,) mm (``gyration_radii``)
    contact: PlatenContact | None = None        # unilateral / Coulomb platen points
    region: object | None = None   # the lattice's elastic continuum (Lattice.continuum)

    @property
    def n_dofs(self) -> int:
        return self.kin.n_dofs


def build_model(lattice, params: FacetParams, loading: Loading, elastic: bool = False,
                volumetric: str = "paper", pin_at: tuple[float, float] | None = None,
                unilateral: bool = False) -> Model:
    """The lattice between its two platens under ``loading``. Platens that let the cells slide
    (frictionless, friction) pin u of the cell nearest ``pin_at`` (mm; default the bottom
    face's centre) against the rigid drift; ``unilateral``: no platen facet carries tension
    (bearings; frictional platens are unilateral in any case)."""
    kin = build_kinematics(lattice, volumetric)
    n = lattice.n_cells
    bottom, top = 3 * n, 3 * (n + 1)
    platen_point = lattice.point_cells[:, 1] < 0
    shear_free = platen_point & (loading.platens == "frictionless")
    prescribed = list(range(bottom, bottom + 3)) + list(range(top, top + 3))
    if loading.platens != "bonded":
        target = np.array(pin_at if pin_at is not None else (0.5 * lattice.width, 0.0))
        k = int(np.argmin(np.hypot(*(lattice.centres - target).T)))
        prescribed.append(3 * k)
    if lattice.continuum is not None:    # a continuum's bearing bodies do not turn
        prescribed += [3 * int(k) + 2 for k in lattice.continuum.bodies]
    contact = None
    coulomb = loading.platens == "friction"
    if unilateral or coulomb:
        contact = PlatenContact(platen_point.copy(),
                                np.where(platen_point & coulomb, loading.friction, np.nan))
    direction = np.zeros(kin.n_dofs)
    direction[top + 1] = loading.sign
    return Model(kin, params, _tension_constants(params, lattice.lij[kin.point_facet]),
                 platen_point, shear_free, np.array(prescribed), direction, top + 1, elastic,
                 gyration_radii(lattice), contact, lattice.continuum)


def gyration_radii(lattice) -> np.ndarray:
    """(n_cells,) rho = sqrt(A / 2 pi) (mm): the radius of gyration of a disc of each cell's
    area A, the one its lumped polar moment has (explicit_dynamics.lumped_masses)."""
    return np.sqrt(lattice.cell_area / (2.0 * np.pi))


def force_weights(model: Model) -> np.ndarray:
    """(n_dofs,) factors that make a residual a force (N/mm): 1 for u and v, 1 / rho for a
    cell's rotation (its moment, N mm/mm, over its radius of gyration: the force at that arm
    that makes it), 1 for the platens' rotations (prescribed)."""
    w = np.ones(model.n_dofs)
    n = len(model.gyration_radius)
    w[2:3 * n:3] = 1.0 / model.gyration_radius
    return w


def force_controlled(model: Model) -> Model:
    """The same model with the top platen's v free, to be loaded by a platen force."""
    return replace(model, prescribed=model.prescribed[model.prescribed != model.top_v_dof])


def law_inputs(model: Model) -> tuple:
    """The compiled law's model arguments (law_kernel.evaluate_points, path_work): its
    constants, elastic, whether contact laws apply, and the per-point arrays sigma_t, H_t,
    platen, shear_free, unilateral, mu (the last two stand-ins without contact laws)."""
    from .law_kernel import law_constants

    contact = model.contact
    return (law_constants(model.params, TANGENT_FLOOR), model.elastic, contact is not None,
            model.const.sigma_t, model.const.H_t, model.platen_point, model.shear_free,
            model.platen_point if contact is None else contact.unilateral,
            model.const.sigma_t if contact is None else contact.mu)


def evaluate(model: Model, eps, state: FacetState, points: np.ndarray,
             tangent: str = "consistent", frozen_history: bool = False) -> FacetResponse:
    """The facet law at ``points`` (indices) for strains ``eps`` = (eps_N, eps_T, eps_V) there;
    platen points elastic, frictionless ones without shear. Compiled (law_kernel.py: the
    same numbers as ``evaluate_reference``, 3-4 x faster on the paper specimen)."""
    from .law_kernel import TANGENTS, evaluate_points

    if tangent not in TANGENTS:
        raise ValueError(f"tangent = {tangent!r}: must be one of {sorted(TANGENTS)}")
    eN, eT, eV = (np.ascontiguousarray(e, dtype=float) for e in eps)
    n = eN.shape[0]
    code = TANGENTS[tangent]
    out = FacetState(eN.copy(), eT.copy(), *(np.empty(n) for _ in range(4)),
                     np.empty(n, bool), np.empty(n))
    D = np.empty((n if code else 0, 2, 3))
    points = np.asarray(points)
    if points.dtype == bool:
        points = np.flatnonzero(points)
    c, elastic, contact, *per_point = law_inputs(model)
    evaluate_points(c, code, frozen_history, elastic, contact, points, *per_point,
                    eN, eT, eV, state.eps_N, state.eps_T, state.sigma_N, state.sigma_T,
                    state.eps_N_max, state.eps_T_max, state.yielded, state.eps_T_slip,
                    out.sigma_N, out.sigma_T, out.eps_N_max, out.eps_T_max, out.yielded,
                    out.eps_T_slip, D)
    return FacetResponse(out.sigma_N, out.sigma_T, D if code else None, out)


def evaluate_reference(model: Model, eps, state: FacetState, points: np.ndarray,
                       tangent: str = "consistent", frozen_history: bool = False
                       ) -> FacetResponse:
    """``evaluate`` in numpy from facet_law.facet_response: the law's definition, and the
    one for contact platens."""
    eN, eT, eV = eps
    p = model.params
    const = TensionConstants(model.const.sigma_t[points], model.const.H_t[points])
    res = facet_response(p, const, eN, eT, eV, state, tangent=tangent, elastic=model.elastic,
                         frozen_history=frozen_history)
    plat = model.platen_point[points]
    if model.elastic or not np.any(plat):
        sN, sT, D = res.sigma_N, res.sigma_T, res.tangent
    else:
        el = facet_response(p, const, eN[plat], eT[plat], eV[plat], state.take(plat),
                            tangent=tangent, elastic=True)
        sN, sT = res.sigma_N.copy(), res.sigma_T.copy()
        sN[plat], sT[plat] = el.sigma_N, el.sigma_T
        D = res.tangent
        if D is not None:
            D = D.copy()
            D[plat] = el.tangent
    if model.contact is not None and not model.elastic and np.any(plat):
        # (an elastic run is linear: its bearings stay in contact and stick)
        sN, sT, D = platen_contact(p, model.contact, points, eN, eT, state, sN, sT, D)
    free = model.shear_free[points]
    if np.any(free):
        sT = np.where(free, 0.0, sT)
        if D is not None:
            D = D.copy()
            D[free, 1, :] = 0.0
    if D is not None and TANGENT_FLOOR > 0 and not model.elastic:
        # a cell whose facets have all cracked open would make the matrix singular: a floor
        # of 1e-6 of the elastic stiffness in the tangent only (stresses are untouched)
        D = D.copy() if D is res.tangent else D
        D[:, 0, 0] += TANGENT_FLOOR * p.E0
        D[:, 1, 1] += TANGENT_FLOOR * p.alpha * p.E0
    state_out = res.state
    if np.any(plat) or np.any(free):
        state_out = replace(res.state, sigma_N=sN, sigma_T=sT)
    return FacetResponse(sN, sT, D, state_out)


def affine_elastic_constants(lattice, params: FacetParams) -> dict[str, float]:
    """E, nu of the lattice under an affine strain (the Voigt bound, plane, unit thickness):
    C = (1/A) sum_p w_p E0 (a a^T + alpha b b^T), eps_N = a . eps, eps_T = b . eps, with
    e = (c_j - c_i)/l; plus the ideal-network relations of docs/theory.md. A zone's lattice:
    its cells' points only (not those of its continuum's bearing bodies, which sit on their
    plate: no strut)."""
    kin_pf = lattice.point_facet
    e = lattice.other_centre() - lattice.centres[lattice.facet_cells[:, 0]]
    length = np.hypot(*e.T)
    e = (e / np.where(length > 0, length, 1.0)[:, None])[kin_pf]
    n, t, point_length = lattice.point_normal, lattice.point_tangent, lattice.point_length
    if lattice.continuum is not None:
        cells = ~np.isin(lattice.point_cells[:, 0], lattice.continuum.bodies)
        e, n, t, point_length, kin_pf = (v[cells] for v in (e, n, t, point_length, kin_pf))

    def voigt(v):   # v^T eps e for eps in Voigt (xx, yy, gamma_xy)
        return np.column_stack([v[:, 0] * e[:, 0], v[:, 1] * e[:, 1],
                                0.5 * (v[:, 0] * e[:, 1] + v[:, 1] * e[:, 0])])

    w = point_length * lattice.lij[kin_pf]
    a, b = voigt(n), voigt(t)
    area = lattice.width * lattice.height
    C = params.E0 * (np.einsum("p,pi,pj->ij", w, a, a)
                     + params.alpha * np.einsum("p,pi,pj->ij", w, b, b)) / area
    S = np.linalg.inv(C)
    al = params.alpha
    return {"E_affine_lattice": float(1.0 / S[1, 1]),
            "nu_affine_lattice": float(-S[0, 1] / S[1, 1]),
            "E_affine_ideal": 2 * params.E0 * (1 + al) / (3 + al),
            "nu_affine_ideal": (1 - al) / (3 + al)}
