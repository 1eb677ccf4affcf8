# Default observation scenario: quad-tree depth eps = 4, A = 2 UAVs, B = 6 targets,
# alpha = 0.5, all UAVs start at the root, E = 1000 steps per episode (the env's default).
env: observation
mode: shared
algo: ppo
total_timesteps: 6000000
time_limit_minutes: 20   # wall-clock budget
seed: 0
n_envs: 16            # episodes; shared mode has n_envs * A = 32 SB3 rows
env_kwargs:
  depth: 4
  n_uavs: 2
  n_targets: 6
  alpha: 0.5
obs_features: flat
agent_id: true
algos:                # algorithm arguments, by --algo
  ppo:
    algo_kwargs:
      n_steps: 256
      batch_size: 2048
      n_epochs: 4
      learning_rate: 0.0003
      gamma: 0.99
      gae_lambda: 0.95
      ent_coef: 0.01
  a2c:
    algo_kwargs:
      n_steps: 16
      learning_rate: 0.0007
      gamma: 0.99
      ent_coef: 0.01
  dqn:
    algo_kwargs:
      buffer_size: 200000
      learning_starts: 10000
      batch_size: 256
      gamma: 0.99
      target_update_interval: 5000
      exploration_fraction: 0.2
policy_kwargs:
  net_arch: [256, 256]
eval_freq: 200000
eval_episodes: 32
checkpoint_freq: 500000
modes:                # overrides by --mode
  coordinator:
    n_envs: 8           # DummyVecEnv copies of uavsurv/ObservationCoordinator-v0
