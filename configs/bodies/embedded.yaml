# The irregular body shipped with tmgym (a ridged contact binary made by code): no files needed.
kind: embedded_irregular
mean_radius: 265.0
density: 3000.0
rotation_period_hours: 19.0
subdivisions: 3
field: grid
