# tmgym/TMRelease-v0 on the irregular body that ships with tmgym (a ridged contact binary made by code, no
# files needed; configs/bodies/embedded.yaml), 265 m mean radius, 3 g/cm^3, 19 h, with the precomputed
# near-body gravity field. Keys not given take the defaults of configs/envs/nominal.yaml.
body:
  kind: embedded_irregular
  mean_radius: 265.0
  density: 3000.0
  rotation_period_hours: 19.0
  field: grid
sites:
  kind: uniform
  n_sites: 1000
  weighting: area
restitution: 0.1
