# tmgym/TMRelease-v0 on the paper's nominal body (1998 SF36 as a 2:1:1 ellipsoid, mean radius 265 m,
# 3 g/cm^3, 19 h). These are exactly the defaults: `gymnasium.make("tmgym/TMRelease-v0")`.
# Every key is also a keyword of gymnasium.make; see docs/environment.md.
body: nominal
sites:
  kind: uniform            # fixed | list | uniform | box
  n_sites: 1000            # Fibonacci lattice of directions
  weighting: area          # draws uniform over the surface area
  holdout_fraction: 0.2
  split_seed: 0
split: all                 # all | train | heldout
restitution: 0.1           # a number, or [low, high] drawn uniformly per episode
friction: 0.0
scale_height: 0.02         # m
max_time: 12000.0          # s; = timeout_penalty * time_scale_s / time_weight, so a marker settling at the
                           # limit scores the time-out's -20: a longer limit pays time-outs over slow settling
release:                   # a number pins a parameter; [low, high] maps an action in [-1, 1]
  offset_east_m: [-50.0, 50.0]
  offset_north_m: [-50.0, 50.0]
  altitude_m: 100.0
  speed_down_mps: [0.0, 0.6]
  velocity_east_mps: [-0.1, 0.1]
  velocity_north_mps: [-0.1, 0.1]
noise:
  distribution: gaussian   # gaussian | uniform | none
  position_std_m: 10.0     # per axis of the site's east/north/up frame
  velocity_std_mps: 0.01
reward:
  time_weight: 1.0
  miss_weight: 1.0
  time_scale_s: 600.0
  miss_scale_m: 10.0
  escape_penalty: 20.0
  timeout_penalty: 20.0
  invalid_penalty: 20.0
