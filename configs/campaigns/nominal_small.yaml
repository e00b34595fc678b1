# A small survey of the paper's nominal body (1998 SF36 as a 2:1:1 ellipsoid, 265 m, 3 g/cm^3, 19 h):
# 150 sites over the whole surface, three policies, two restitutions, 100 Monte Carlo releases each
# (the paper's 10 m / 1 cm/s dispersion), plus the oracle's searches. 2-3 minutes on 2 shared cores (docs/benchmarks.md):
#   tmgym-campaign run configs/campaigns/nominal_small.yaml && tmgym-campaign report configs/campaigns/nominal_small.yaml
name: nominal_small
description: >
  The nominal ellipsoid surveyed on a 150-site Fibonacci lattice: the analytic optimum (eq. 11), the
  mission's nominal release (20 cm/s from 100 m) and a per-site numerical optimum (CMA-ES, small budget),
  at e = 0.1 and 0.3, 100 releases per site, policy and e.
body: nominal
env_config: nominal          # configs/envs/nominal.yaml: 100 m release, 10 m / 1 cm/s Gaussian dispersion
env: {}                      # environment keys to override (noise, release ranges, reward, friction, ...)
sites:
  kind: lattice              # lattice (Fibonacci, n_sites) | grid (n_lat x n_lon) | list ([[lat, lon], ...])
  n_sites: 150
policies: [analytic, nominal, oracle]   # or {name: ppo, spec: runs/<run>/model.zip}
oracle:                      # the oracle's per-site search budget (agents.policies.OracleSettings)
  samples: 48
  population: 10
  iterations: 5
restitution: [0.1, 0.3]
releases_per_site: 100
chunk_size: 100              # releases per chunk = one simulator batch
seed: 0
retries: 2
output_dir: results/campaigns/nominal_small
report_dir: reports/campaigns/nominal_small
