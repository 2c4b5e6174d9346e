"""Single-facet driver: one computational point along a prescribed total-strain path."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import CaseError
from .facet_law import FacetState, facet_response, tension_constants
from .params import FacetParams

PATH_HEADER = ("eps_N", "eps_T", "eps_V")
OUT_COLUMNS = PATH_HEADER + ("sigma_N", "sigma_T", "eps_N_max", "eps_T_max", "eps_T_slip",
                             "yielded", "work_density")


def drive(p: FacetParams, length: float, path: np.ndarray) -> dict[str, np.ndarray]:
    """Run the path (rows eps_N, eps_T, eps_V), committing every step in order.

    work_density: cumulative work per unit volume (MPa = N mm/mm^3) by the trapezoidal rule;
    times the strut length it is the work per unit facet area (N/mm).
    """
    if not np.isfinite(length) or length <= 0:
        raise CaseError(f"--length = {length}: must be > 0 (mm)")
    c = tension_constants(p, np.array([float(length)]))
    state = FacetState.virgin(1)
    n = len(path)
    out = {k: np.zeros(n) for k in OUT_COLUMNS}
    for k in range(n):
        e = path[k]
        r = facet_response(p, c, e[0:1], e[1:2], e[2:3], state, tangent="none")
        state = r.state
        out["sigma_N"][k], out["sigma_T"][k] = r.sigma_N[0], r.sigma_T[0]
        out["eps_N_max"][k], out["eps_T_max"][k] = state.eps_N_max[0], state.eps_T_max[0]
        out["eps_T_slip"][k] = state.eps_T_slip[0]
        out["yielded"][k] = float(state.yielded[0])
    for j, name in enumerate(PATH_HEADER):
        out[name] = path[:, j].copy()
    dN = np.diff(path[:, 0], prepend=0.0)
    dT = np.diff(path[:, 1], prepend=0.0)
    sN_prev = np.concatenate([[0.0], out["sigma_N"][:-1]])
    sT_prev = np.concatenate([[0.0], out["sigma_T"][:-1]])
    out["work_density"] = np.cumsum(0.5 * ((out["sigma_N"] + sN_prev) * dN
                                           + (out["sigma_T"] + sT_prev) * dT))
    return out


def read_path(path: str | Path) -> np.ndarray:
    path = Path(path)
    try:
        header = path.read_text().splitlines()[0].strip()
    except (FileNotFoundError, IndexError):
        raise CaseError(f"{path}: strain path file missing or empty") from None
    except UnicodeDecodeError:
        raise CaseError(f"{path}: not a text file in UTF-8 (a CSV strain path)") from None
    except OSError as exc:
        raise CaseError(f"{path}: cannot read the strain path ({exc.strerror})") from None
    if tuple(h.strip() for h in header.split(",")) != PATH_HEADER:
        raise CaseError(f"{path}: header must be {','.join(PATH_HEADER)}")
    if not any(ln.strip() for ln in path.read_text().splitlines()[1:]):
        raise CaseError(f"{path}: no rows after the header (eps_N,eps_T,eps_V per step)")
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise CaseError(f"{path}: rows must be three numbers ({exc})") from None
    if data.shape[1] != 3 or not np.all(np.isfinite(data)):
        raise CaseError(f"{path}: rows must be three finite numbers eps_N,eps_T,eps_V")
    return data


def write_output(path: str | Path, out: dict[str, np.ndarray]) -> None:
    data = np.column_stack([out[k] for k in OUT_COLUMNS])
    np.savetxt(path, data, delimiter=",", header=",".join(OUT_COLUMNS), comments="",
               fmt="%.10g")
