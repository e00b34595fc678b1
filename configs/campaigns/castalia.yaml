# 4769 Castalia's radar shape model (Hudson & Ostro 1994) scaled, as in the paper, to a mean radius of
# 265 m (3 g/cm^3, 19 h about the axis of maximum inertia). The shape file is not in the repository: see
# README "Shape models"; the path is relative to the working directory or the project root.
# As written this is a survey this 2-core machine finishes in about ten minutes:
#   tmgym-campaign run configs/campaigns/castalia.yaml && tmgym-campaign report configs/campaigns/castalia.yaml
# For the paper-on-scale survey on a Ray cluster (see docs/benchmarks.md, "Campaigns"): n_sites: 10000,
# policies: [analytic, nominal, oracle, {name: ppo, spec: runs/<run>/model.zip}], releases_per_site: 1000,
# chunk_size: 1000, and `tmgym-campaign run ... --address <head>:6379`.
name: castalia
description: >
  Castalia (radar shape model, scaled to 265 m) surveyed on a 200-site Fibonacci lattice with the analytic
  optimum (eq. 11) and the mission's nominal release, at e = 0.1 and 0.3, 100 releases per site, policy and e.
body:                        # as tmgym.bodies.load_body takes it (`body: castalia` = configs/bodies/castalia.yaml)
  kind: polyhedron
  path: ../shared/shapes/castalia.obj
  unit: km
  mean_radius: 265.0         # m, volume-equivalent
  density: 3000.0            # kg/m^3
  rotation_period_hours: 19.0
  field: grid                # precomputed near-body gravity (built once per shape, cached on disk)
env_config: nominal
env: {}
sites:
  kind: lattice
  n_sites: 200
policies: [analytic, nominal]
restitution: [0.1, 0.3]
releases_per_site: 100
chunk_size: 100
seed: 0
retries: 2
output_dir: results/campaigns/castalia
report_dir: reports/campaigns/castalia
