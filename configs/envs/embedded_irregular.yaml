# tmgym/TMRelease-v0 on the embedded irregular body that ships with tmgym (made by code, no files needed),
# 265 m mean radius, 3 g/cm^3, 19 h. Keys not given take the defaults of configs/envs/nominal.yaml.
body:
  kind: embedded_irregular
sites:
  kind: uniform
  n_sites: 1000
  weighting: area
restitution: 0.1
