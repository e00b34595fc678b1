# PPO on the nominal ellipsoid, short: the main job's run (scripts/main.py, `make demo`), a few minutes on 2 cores.
algo: ppo
env:
  config: nominal              # configs/envs/nominal.yaml
  overrides:                   # any key of configs/envs/*.yaml
    split: train               # the held-out 20% of the 1000 lattice sites are never trained on
    restitution: [0.05, 0.35]  # drawn per episode, observed by the agent
seed: 0
n_timesteps: 250000            # environment steps = releases (the eval curve flattens by ~150 k)
n_envs: 256                    # episodes per batched simulator call (TMReleaseSB3VecEnv)
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
  activation_fn: tanh
  log_std_init: -1.0
normalize:
  norm_obs: true
  norm_reward: true
n_steps: 8                     # rollout = n_steps * n_envs = 2048 releases
batch_size: 512
n_epochs: 10
learning_rate: 3.0e-4
gamma: 0.0                     # one release per episode: the return is the reward
gae_lambda: 0.95
clip_range: 0.2
ent_coef: 0.0
vf_coef: 0.5
max_grad_norm: 0.5
eval:
  eval_freq: 50000
  n_eval_episodes: 1024
  n_envs: 256
  split: heldout
  seed: 1000000
checkpoint:
  save_freq: 100000
  keep: 3
torch_threads: 1
