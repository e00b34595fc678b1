# 4769 Castalia (Hudson & Ostro 1994 radar model) scaled to the paper's 265 m mean radius.
# The shape file is not in the repository (see README, "Shape models"); this path is read relative to
# this file, then the working directory, then the project root.
kind: polyhedron
path: ../../../shared/shapes/castalia.obj
unit: km
mean_radius: 265.0
density: 3000.0
rotation_period_hours: 19.0
principal_axes: true
field: grid
