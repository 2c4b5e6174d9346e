"""Test set-ups (scenes) as plug-ins: each owns its specimen's shape, boundary conditions,
gauges, curve columns and stop measures, and reads its own ``[loading]`` table; ``[loading]
kind`` picks it from the registry (docs/case_file.md, "Scenes").

A scene is an object with ``kinds`` (the ``[loading] kind`` values it serves) and the methods
of ``base.Scene``; ``register_scene`` adds one (uniaxial compression and tension, notched
three-point bending and the splitting of a disk are registered below; a test or a script can
add its own). Optional hooks a scene may have: ``shapes`` (the specimen shapes it takes,
default ("rectangle",); splitting: ("disk",)), ``tables`` (further case-file tables its
``parse`` reads by keyword, e.g. [notch]), ``check`` (its settings against the specimen's size),
``solver_defaults`` ([solver] keys it sets unless the file does), ``boundary`` (its edit of
the tessellated lattice: bearings, a notch), ``curve_measures`` (summary.json's measures of
its curve) and ``curve_plot`` (curve.png's axes).
"""

from __future__ import annotations

from ..errors import registered
from .base import Scene
from .bending import THREE_POINT_BENDING, BendingCase
from .splitting import SPLITTING, SplittingCase
from .uniaxial import UNIAXIAL, LoadingCase

SCENES: dict[str, Scene] = {}


def register_scene(scene: Scene) -> Scene:
    """Register ``scene`` under each of its ``kinds``; returns it."""
    for kind in scene.kinds:
        SCENES[kind] = scene
    return scene


def scene_for(kind: str) -> Scene:
    """The scene of ``[loading] kind`` (a one-line CaseError if there is none)."""
    return registered(SCENES, kind, "[loading] kind")


register_scene(UNIAXIAL)
register_scene(THREE_POINT_BENDING)
register_scene(SPLITTING)

__all__ = ["SCENES", "BendingCase", "LoadingCase", "Scene", "SplittingCase", "register_scene",
           "scene_for"]
