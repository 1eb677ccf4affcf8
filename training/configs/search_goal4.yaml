# Learned coordinators (docs/training.md), goal 4: one policy for several grids and team sizes, evaluated without retraining
# on held-out ones (12x12 with A = 5: neither the grid nor the team size is in the mix) and
# with another communication range and packet loss. Goal 1's recipe (MaskablePPO warm-started
# by behaviour cloning of DDI, then PPO with a fading imitation loss, shaping) on size-free
# inputs: a fixed 23x23 ego window (the whole of a 12x12 grid from any cell) and the UAV's
# index as one number (training/features.py), over a mix of four configurations
# (training/mix.py). One command per seed:
#     python -m training.train --config training/configs/search_goal4.yaml --seed S \
#         --out runs/goal4_sS
env: search
mode: shared
algo: maskable_ppo
total_timesteps: 50000000
time_limit_minutes: 40   # per run (the issue allows 60)
seed: 0
n_envs: 16            # unused with a mix: each component has its own n_envs
env_kwargs:           # shared by the mix's components (goal 1's setting)
  grid_shape: [8, 8]
  n_uavs: 2
  n_targets: 1
  p: 0.9
  q: 0.2
  comm_range: .inf
  merge: bu
  comm_topology: uav
  start: ground_station
mix:                  # grids and teams; 12x12 and A = 5 are held out
  - {grid_shape: [8, 8], n_uavs: 2, n_envs: 16}
  - {grid_shape: [8, 8], n_uavs: 3, n_envs: 10}
  - {grid_shape: [10, 10], n_uavs: 3, n_envs: 10}
  - {grid_shape: [10, 10], n_uavs: 4, n_envs: 8}
  - {grid_shape: [10, 10], n_uavs: 6, n_envs: 6}
obs_features: ego
ego_window: 23
agent_id: scalar
critic: local
shaping:
  entropy: 1.0
  confirm: 0.5
imitation:
  expert: DDI
  episodes: 1000        # 200 per component
  epochs: 10
  batch_size: 512
  learning_rate: 0.001
  value_coef: 0.5
  loss_coef: 0.5
  fade_timesteps: 1500000
  steps_per_rollout: 4
algos:
  maskable_ppo:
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
eval_freq: 500000
eval_episodes: 40     # per component
eval_deterministic: false
checkpoint_freq: 1000000
