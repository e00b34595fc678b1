# The paper's model of 1998 SF36: a 2:1:1 ellipsoid of 265 m mean radius, 3 g/cm^3, 19 h.
kind: ellipsoid
shape_ratio: [2.0, 1.0, 1.0]
mean_radius: 265.0
density: 3000.0
rotation_period_hours: 19.0
