env: search
mode: shared
algo: maskable_ppo
config: training/configs/search_goal4.yaml
total_timesteps: 50000000
seed: 0
n_envs: 16
out: runs/goal4_s0
overwrite: false
env_kwargs:
  grid_shape:
  - 8
  - 8
  n_uavs: 2
  n_targets: 1
  p: 0.9
  q: 0.2
  comm_range: .inf
  merge: bu
  comm_topology: uav
  start: ground_station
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
  net_arch:
  - 256
  - 256
obs_features: ego
agent_id: scalar
ego_window: 23
mix:
- grid_shape:
  - 8
  - 8
  n_uavs: 2
  n_envs: 16
- grid_shape:
  - 8
  - 8
  n_uavs: 3
  n_envs: 10
- grid_shape:
  - 10
  - 10
  n_uavs: 3
  n_envs: 10
- grid_shape:
  - 10
  - 10
  n_uavs: 4
  n_envs: 8
- grid_shape:
  - 10
  - 10
  n_uavs: 6
  n_envs: 6
shaping:
  entropy: 1.0
  confirm: 0.5
critic: local
imitation:
  expert: DDI
  episodes: 1000
  epochs: 10
  batch_size: 512
  learning_rate: 0.001
  value_coef: 0.5
  loss_coef: 0.5
  fade_timesteps: 1500000
  steps_per_rollout: 4
eval_freq: 500000
eval_episodes: 40
eval_seed: 1000000000
eval_deterministic: false
checkpoint_freq: 1000000
time_limit_minutes: 40
progress_bar: true
tensorboard: true
device: cpu
torch_threads: 1
verbose: 0
