# tmgym/TMRelease-v0 on the paper's second body: the radar shape of 4769 Castalia scaled to a mean radius of
# 265 m (3 g/cm^3, 19 h), with the precomputed near-body gravity field. Shape models are not part of the
# repository; the path is read from the working directory, then the project root. Point it at your copy with
#   gym.make("tmgym/TMRelease-v0", config="castalia", body={"path": "/data/castalia.obj"})
# Keys not given take the defaults of configs/envs/nominal.yaml.
body:
  kind: polyhedron
  path: ../shared/shapes/castalia.obj
  unit: km
  mean_radius: 265.0
  density: 3000.0
  rotation_period_hours: 19.0
  principal_axes: true
  field: grid
sites:
  kind: uniform
  n_sites: 1000
  weighting: area
restitution: 0.1
