# PPO on the nominal ellipsoid, long: 1.5 M releases, about 20 min on the 2-core machine (18.5 min measured).
# The main job uses ppo_short (250 k releases, a few minutes); this one trains 5x longer with a wider
# net, a larger batch and a decaying learning rate, for the last few per cent of the gap to the oracle:
#   tmgym-train --config ppo_long --run-dir runs/ppo_long
#   python scripts/main.py --train-config ppo_long --run-dir runs/ppo_long --out reports/benchmark_long.md
algo: ppo
env:
  config: nominal
  overrides:
    split: train
    restitution: [0.05, 0.35]
seed: 0
n_timesteps: 1500000
n_envs: 512
policy: MlpPolicy
policy_kwargs:
  net_arch: [128, 128]
  activation_fn: tanh
  log_std_init: -1.0
normalize:
  norm_obs: true
  norm_reward: true
n_steps: 8                     # rollout = 4096 releases
batch_size: 1024
n_epochs: 10
learning_rate: lin_5.0e-4      # rl-zoo3 notation: linear decay to 0
gamma: 0.0
gae_lambda: 0.95
clip_range: 0.2
ent_coef: 0.0
vf_coef: 0.5
max_grad_norm: 0.5
eval:
  eval_freq: 100000
  n_eval_episodes: 1024
  n_envs: 256
  split: heldout
  seed: 1000000
checkpoint:
  save_freq: 250000
  keep: 3
torch_threads: 1
