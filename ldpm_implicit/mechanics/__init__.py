"""Stage 4: rigid-cell kinematics, the LDPM facet law, assembly."""
