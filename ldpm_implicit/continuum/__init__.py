"""Stage between the tessellation and the mechanics: an elastic continuum where the specimen
needs no particles (``[model] adaptive``, docs/adaptive.md). mesh.py meshes it beside a zone
of particles, elastic.py assembles it (scikit-fem) and condenses it onto the lattice's DOFs,
region.py is what the mechanics sees of it, presolve.py chooses the zone, zone.py joins them.
"""
