# The benchmark against the analytic optimum (agents/benchmark/, run by scripts/main.py).
train_config: ppo_short        # configs/train/ppo_short.yaml: the PPO run the main job trains
env_config: nominal            # evaluation environment (configs/envs/nominal.yaml)
n_sites: 12                    # well-spread sites of the held-out split (never trained on)
restitution: 0.1               # the paper's design value: every held-out site
spread: [0.05, 0.3]           # the ends of the training range [0.05, 0.35] ...
n_spread_sites: 6              # ... at the first 6 of those sites
episodes: 500                  # Monte Carlo releases per (policy, site, e), seeds seed .. seed+499
seed: 0
oracle:                        # agents.policies.OracleSettings: CMA-ES on common random numbers
  samples: 128
  population: 12
  iterations: 30
convergence_site: auto         # site of the oracle budget study and the close-up (auto: where eq. (11) loses most)
convergence_budgets: [[32, 10], [64, 20], [128, 30], [256, 30]]   # [samples, generations]
