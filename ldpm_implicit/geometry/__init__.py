"""Stage 1-2: aggregate shapes (super-ellipses), grading, random generation and placement."""

from .generate import generate_mesostructure
from .grading import ParticleSet, generate_particles, interval_areas
from .placement import Mesostructure, place_particles

__all__ = ["Mesostructure", "ParticleSet", "generate_mesostructure", "generate_particles",
           "interval_areas", "place_particles"]
