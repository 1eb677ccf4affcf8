# Learned coordinators (docs/training.md), goal 1 with the centralized critic (MAPPO-style: the critic sees state(), each
# actor its own observation), 18 minutes of PPO per run; otherwise search_goal1.yaml: search
# 8x8, A = 2, B = 1, learned policy faster than DDI at no higher error rate, MaskablePPO
# warm-started by behaviour cloning of DDI, then PPO with a fading imitation loss.
# One command per seed: python -m training.train \
#     --config training/configs/search_goal1_central.yaml --seed S --out runs/goal1c18_sS
env: search
mode: shared
algo: maskable_ppo
total_timesteps: 20000000
time_limit_minutes: 18   # the issue allows 60
seed: 0
n_envs: 32            # episodes; 64 SB3 rows
env_kwargs:
  grid_shape: [8, 8]
  n_uavs: 2
  n_targets: 1
  p: 0.9
  q: 0.2
  comm_range: .inf
  merge: bu
  comm_topology: uav
  start: ground_station
obs_features: ego
agent_id: true
critic: central
shaping:
  entropy: 1.0
  confirm: 0.5
imitation:
  expert: DDI           # behaviour cloning of DDI's moves (its own random stream per episode)
  episodes: 1000        # ~105k (observation, move) pairs on the training seeds seed, seed+1, ...
  epochs: 10
  batch_size: 512
  learning_rate: 0.001
  value_coef: 0.5       # the critic learns DDI's (shaped) returns too
  loss_coef: 0.5        # imitation loss beside PPO's, fading linearly ...
  fade_timesteps: 1500000   # ... to 0 at 1.5 M agent-steps
  steps_per_rollout: 4
algos:
  maskable_ppo:
    algo_kwargs:
      n_steps: 128
      batch_size: 2048
      n_epochs: 4
      learning_rate: 0.0001   # smaller steps than from scratch: keep what cloning gave
      gamma: 0.99
      gae_lambda: 0.95
      ent_coef: 0.001
      clip_range: 0.2
  ppo:
    algo_kwargs:
      n_steps: 128
      batch_size: 2048
      n_epochs: 4
      learning_rate: 0.0001
      gamma: 0.99
      gae_lambda: 0.95
      ent_coef: 0.001
      clip_range: 0.2
policy_kwargs:
  net_arch: [256, 256]
eval_freq: 250000
eval_episodes: 200
eval_deterministic: false
checkpoint_freq: 500000
