"""A zone of particles in an elastic continuum, end to end: the scene's zone (a full-height
strip), its aggregates (generated in it, or cut from the whole specimen's), its lattice, the
lattice's own elastic constants, and the continuum around it (``[model] adaptive``)."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from ..geometry.placement import Mesostructure
from ..geometry.superellipse import half_extents
from .elastic import ElasticConstants
from .region import surround

Intervals = tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class Zone:
    """The strip x in [x0, x1] (mm) of the specimen that is particles, the bearing strips
    outside it on the bottom and top faces (specimen x ranges: they hold the continuum),
    and how it was chosen (``presolve``)."""

    x0: float
    x1: float
    bottom: Intervals = ()
    top: Intervals = ()
    presolve: object = None

    @property
    def width(self) -> float:
        return self.x1 - self.x0


def cut_mesostructure(meso: Mesostructure, x0: float, x1: float) -> Mesostructure:
    """The particles of ``meso`` that lie wholly (enlarged) in the strip [x0, x1], in the
    strip's coordinates (x - x0; width x1 - x0)."""
    hx, _ = half_extents(meso.a_enl, meso.b_enl, meso.m, meso.angle)
    keep = (meso.x - hx >= x0) & (meso.x + hx <= x1)
    fields = {k: getattr(meso, k)[keep] for k in ("y", "a", "b", "m", "angle", "interval",
                                                   "a_enl", "b_enl")}
    return replace(meso, width=x1 - x0, x=meso.x[keep] - x0, **fields)


def on_grid(zone: Zone, spacing: float) -> Zone:
    """The zone widened about its centre until x0 is a multiple of the tessellation's grid
    ``spacing`` (mm): the zone's grid points are then the whole specimen's (the grid's
    columns start at x = 0), and so, away from its cut faces, are its cells."""
    x0 = np.floor(zone.x0 / spacing + 1e-9) * spacing
    return replace(zone, x0=float(x0), x1=float(zone.x1 + (zone.x0 - x0)))


def zone_case(case, zone: Zone):
    """The case of the zone's strip alone (its width; everything else the case's)."""
    return replace(case, specimen=replace(case.specimen, width=zone.width))


def lattice_constants(lattice, material, plane: str = "stress") -> ElasticConstants:
    """The lattice's own E and nu: a linear solve of it as a specimen between frictionless
    platens (solvers.static.apparent_elastic); for plane strain, the 3D constants that give
    the same plane stiffness (nu = nu'/(1 + nu'), E = E'(1 - nu^2))."""
    from ..mechanics.loading import Loading
    from ..mechanics.model import build_model
    from ..solvers.static import apparent_elastic, elastic_solution, make_system

    model = build_model(lattice, material.params, Loading("compression", "frictionless"),
                        elastic=True, volumetric=material.volumetric)
    system = make_system(model)
    try:
        sol = elastic_solution(system, 1e-4 * lattice.height)
        app = apparent_elastic(lattice, sol["q"], sol["f"], model)
    finally:
        system.destroy()
    E, nu = app["E_apparent"], app["nu_apparent"]
    if plane == "strain":
        nu = nu / (1.0 + nu)
        E = E * (1.0 - nu**2)
    return ElasticConstants(E, nu, plane)


def zone_lattice(case, meso_whole: Mesostructure | None = None):
    """The case's zone of particles with its continuum: (lattice, meso of the zone, zone,
    summary). ``meso_whole``: the whole specimen's aggregates to cut the zone's from
    ([model] zone_aggregates = "whole"); None: generated in the zone."""
    from ..scenes import scene_for

    t0 = time.perf_counter()
    load = case.require_loading()
    scene = scene_for(load.kind)
    zone = on_grid(scene.zone(load, case.specimen, case.aggregates.d_max,
                              case.model.first_threshold), case.spacing())
    presolve_s = time.perf_counter() - t0
    lattice, meso, summary = strip_lattice(case, zone, meso_whole)
    summary["wall_time_s"] = {"presolve_s": presolve_s, **summary["wall_time_s"]}
    return lattice, meso, zone, summary


def strip_lattice(case, zone: Zone, meso_whole: Mesostructure | None = None,
                  constants: ElasticConstants | None = None, size: float | None = None):
    """The lattice of ``zone``'s strip in its continuum: (lattice, meso of the zone,
    summary). ``constants``: the continuum's (None: measured on this zone's lattice);
    ``size``: its elements' (mm; None: the strip's mean cell size). A zone that grows keeps
    its first constants and size (continuum/grow.py)."""
    from ..geometry import generate_mesostructure
    from ..scenes import scene_for
    from ..tessellation import tessellate

    load = case.require_loading()
    scene = scene_for(load.kind)
    sub = zone_case(case, zone)
    t1 = time.perf_counter()
    if meso_whole is not None:
        meso, times = cut_mesostructure(meso_whole, zone.x0, zone.x1), {}
    else:
        meso, times = generate_mesostructure(sub)
    t2 = time.perf_counter()
    raw = tessellate(sub, meso)
    t3 = time.perf_counter()
    if constants is None:
        constants = lattice_constants(raw, case.material, case.model.plane)
    lattice = raw
    edit = getattr(scene, "boundary", None)
    if edit is not None:
        lattice = edit(raw, load)
    if size is None:
        size = float(np.sqrt(lattice.cell_area.mean()))
    lattice = surround(lattice, case.specimen.width, zone.x0, constants, zone.bottom,
                       size=size, top=zone.top, radius=case.aggregates.d_max)
    region = lattice.continuum
    t4 = time.perf_counter()
    summary = {"x0_mm": zone.x0, "x1_mm": zone.x1, "width_mm": zone.width,
               "share_of_specimen": zone.width / case.specimen.width,
               "threshold": case.model.threshold,
               "first_threshold": case.model.first_threshold,
               "aggregates": "whole" if meso_whole is not None else "own",
               "n_particles": int(meso.n),
               "n_cells": int(lattice.n_cells - len(region.bodies)),
               "bearing_bodies": int(len(region.bodies)),
               "continuum": case.model.continuum, "E_MPa": constants.E, "nu": constants.nu,
               "element_size_mm": size,
               "continuum_nodes": region.n_nodes, "continuum_elements": region.n_elements,
               "coupling_nnz": int(region.K.nnz),
               "wall_time_s": {"aggregates_s": t2 - t1,
                               **{k: float(v) for k, v in times.items()},
                               "tessellation_s": t3 - t2, "continuum_s": t4 - t3}}
    return lattice, meso, summary
