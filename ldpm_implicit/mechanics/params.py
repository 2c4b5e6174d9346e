"""Facet-law parameters (paper Table 1, from Cusatis et al. 2011 Part II) with their ranges.

This dataclass owns every facet parameter and its default; ``cases/material_table1.toml`` is the
same set written out with units (a test keeps the two equal).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from ..errors import CaseError
from ..tomltable import Table, load_toml


@dataclass(frozen=True)
class FacetParams:
    """LDPM facet parameters. Stresses and moduli in MPa, lengths in mm."""

    E0: float = 32081.0        # MPa, normal modulus of the facet (E_s = E_0 of eq 21)
    alpha: float = 0.25        # -, shear-normal coupling (eq 17)
    sigma_t: float = 3.7       # MPa, tensile strength
    l_t: float = 50.0          # mm, characteristic length, l_t = 2 E0 G_t / sigma_t^2
    r_st: float = 1.9          # -, sigma_s / sigma_t
    n_t: float = 1.0           # -, softening exponent of H(omega) (eq 30)
    sigma_c0: float = 100.0    # MPa, compressive yield stress (eq 33)
    Hc0_ratio: float = 0.4     # -, H_c0 / E0 (eq 38)
    kappa_c0: float = 4.0      # -, eps_c1 / eps_c0 (eq 37)
    kappa_c1: float = 1.0      # -, (eq 38)
    kappa_c2: float = 5.0      # -, (eq 38)
    mu_0: float = 0.2          # -, initial friction coefficient (eq 42)
    mu_inf: float = 0.0        # -, asymptotic friction coefficient (eq 42)
    sigma_N0: float = 600.0    # MPa, transitional normal stress (eq 42)
    k_t: float = 0.8           # -, tensile unloading parameter
    Ed_ratio: float = 1.0      # -, E_d / E0, compressive unloading modulus
    beta: float = 0.0          # -, deviatoric weight in eps_DV (eq 34); public codes use 0

    @property
    def G_t(self) -> float:
        """N/mm (= MPa mm): fracture energy in pure tension, G_t = l_t sigma_t^2 / (2 E0)."""
        return self.l_t * self.sigma_t**2 / (2.0 * self.E0)

    @property
    def sigma_s(self) -> float:
        return self.r_st * self.sigma_t


# (low, high, low open, high open) of each field; None = unbounded.
RANGES = {
    "E0": (0.0, None, True, False), "alpha": (0.0, 1.0, True, False),
    "sigma_t": (0.0, None, True, False), "l_t": (0.0, None, True, False),
    "r_st": (0.0, None, True, False), "n_t": (0.0, None, False, False),
    "sigma_c0": (0.0, None, True, False), "Hc0_ratio": (0.0, None, False, False),
    "kappa_c0": (1.0, None, False, False), "kappa_c1": (0.0, None, False, False),
    "kappa_c2": (0.0, None, False, False), "mu_0": (0.0, None, False, False),
    "mu_inf": (0.0, None, False, False), "sigma_N0": (0.0, None, True, False),
    "k_t": (0.0, 1.0, False, False), "Ed_ratio": (0.0, None, True, False),
    "beta": (0.0, 1.0, False, False),
}


def parse_params(data: dict, path: str = "material") -> FacetParams:
    """Read a [material] table; missing keys take Table 1 values. Raises CaseError."""
    t = Table(data, path)
    defaults = FacetParams()
    values = {}
    for f in fields(FacetParams):
        lo, hi, lo_open, hi_open = RANGES[f.name]
        values[f.name] = t.number(f.name, getattr(defaults, f.name), lo=lo, hi=hi,
                                  lo_open=lo_open, hi_open=hi_open)
    t.finish()
    if values["mu_0"] < values["mu_inf"]:
        raise CaseError(f"[{path}] mu_0 = {values['mu_0']}: must be >= mu_inf = "
                        f"{values['mu_inf']}")
    return FacetParams(**values)


def read_params(path) -> FacetParams:
    """A parameter file: a [material] table, or the keys at top level."""
    data = load_toml(path, "parameter file")
    if "material" in data:
        extra = sorted(set(data) - {"material"})
        if extra:
            raise CaseError(f"{path}: unknown key {extra[0]} beside [material]")
        return parse_params(data["material"])
    return parse_params(data)


@dataclass(frozen=True)
class Material:
    """A case's ``[material]``: the facet parameters (Table 1 defaults), law: "ldpm" |
    "elastic", and the volumetric strain form: "paper" ((A - A0)/A0, eq 36) | "mean_normal"
    ((A - A0)/(2 A0))."""

    params: FacetParams = field(default_factory=FacetParams)
    law: str = "ldpm"
    volumetric: str = "paper"


def parse_material(t: Table) -> Material:
    """A case file's [material] table (``t``)."""
    law = t.choice("law", ("ldpm", "elastic"), "ldpm")
    volumetric = t.choice("volumetric", ("paper", "mean_normal"), "paper")
    rest = {k: v for k, v in t.data.items() if k not in ("law", "volumetric")}
    return Material(parse_params(rest), law, volumetric)
