"""Test set-ups (scenes) as plug-ins: each owns its specimen's shape, boundary conditions,
gauges, curve columns and stop measures, and reads its own ``[loading]`` table; ``[loading]
kind`` picks it from the registry (docs/case_file.md, "Scenes").

A scene is an object with ``kinds`` (the ``[loading] kind`` values it serves) and the methods
of ``base.Scene``; ``register_scene`` adds one (uniaxial compression and tension are
registered below; a test or a script can add its own).
"""

from __future__ import annotations

from ..errors import registered
from .base import Scene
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

__all__ = ["SCENES", "LoadingCase", "Scene", "register_scene", "scene_for"]
