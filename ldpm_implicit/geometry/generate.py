"""Stages 1-2 together: a case's aggregates generated and placed, with wall times."""

from __future__ import annotations

import time

import numpy as np

from .grading import generate_particles
from .inputs import SpecimenInputs
from .placement import Mesostructure, place_particles


def generate_mesostructure(case: SpecimenInputs, progress: bool = False
                           ) -> tuple[Mesostructure, dict[str, float]]:
    """Generate and place the aggregates of ``case``; returns the mesostructure and timings (s).

    One random stream seeded by ``case.seed`` drives both stages, so a seed fixes the specimen.
    """
    rng = np.random.default_rng(case.seed)
    t0 = time.perf_counter()
    spec = case.specimen
    particles = generate_particles(case.aggregates, spec.area, rng)
    t1 = time.perf_counter()
    meso = place_particles(particles, case.aggregates, spec, rng, progress=progress)
    t2 = time.perf_counter()
    return meso, {"generation_s": t1 - t0, "placement_s": t2 - t1}
