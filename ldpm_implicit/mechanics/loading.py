"""Loading type and platen contact of a uniaxial test (see mechanics/model.py)."""

from __future__ import annotations

from dataclasses import dataclass

LOADINGS = ("compression", "tension")
PLATENS = ("bonded", "frictionless", "friction")


@dataclass(frozen=True)
class Loading:
    """kind: compression | tension; platens: bonded | frictionless | friction (Coulomb with
    the coefficient ``friction``, mechanics/contact.py); see the module doc."""

    kind: str = "compression"
    platens: str = "frictionless"
    friction: float = 0.0

    @property
    def sign(self) -> float:
        return -1.0 if self.kind == "compression" else 1.0
