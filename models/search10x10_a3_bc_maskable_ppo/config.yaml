env: search
mode: shared
algo: maskable_ppo
config: training/configs/search_goal2.yaml
total_timesteps: 20000000
seed: 0
n_envs: 32
out: runs/goal2_s0
overwrite: false
env_kwargs:
  scenario: fig5_6
  n_uavs: 3
  merge: bu
  comm_topology: uav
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
agent_id: true
shaping:
  entropy: 1.0
  confirm: 0.5
critic: local
imitation:
  expert: DDI
  episodes: 600
  epochs: 10
  batch_size: 512
  learning_rate: 0.001
  value_coef: 0.5
  loss_coef: 0.5
  fade_timesteps: 1500000
  steps_per_rollout: 4
eval_freq: 250000
eval_episodes: 200
eval_seed: 1000000000
eval_deterministic: false
checkpoint_freq: 500000
time_limit_minutes: 12
progress_bar: false
tensorboard: true
device: cpu
torch_threads: 1
verbose: 0
