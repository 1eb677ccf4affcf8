# Default search scenario: 8x8 grid, A = 2 UAVs, B = 1 target, p = 0.9, q = 0.2,
# unlimited communication range, belief-update (BU) merging. The UAVs start at the ground station
# (0, 0) as in the thesis's section 5.4.1, so the comparison with CDI/DDI is on equal terms.
env: search
mode: shared
algo: ppo
total_timesteps: 6000000
time_limit_minutes: 20   # minutes of training (after any cloning): training stops at 20 min
seed: 0
n_envs: 32            # episodes; shared mode has n_envs * A = 64 SB3 rows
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
obs_features: ego     # maps re-centred on the UAV (training/features.py)
agent_id: true
shaping:              # potential-based, training/features.py
  entropy: 1.0        # w_H: information gathered, 1 - mean cell entropy
  confirm: 0.5        # w_C: log-odds progress of the most advanced cell towards theta_plus
algos:                # algorithm arguments, by --algo
  ppo:
    algo_kwargs:
      n_steps: 128
      batch_size: 2048
      n_epochs: 4
      learning_rate: 0.0003
      gamma: 0.99
      gae_lambda: 0.95
      ent_coef: 0.01
      clip_range: 0.2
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
      train_freq: 1
      gradient_steps: 1
      target_update_interval: 5000
      exploration_fraction: 0.2
policy_kwargs:
  net_arch: [256, 256]
eval_freq: 250000
eval_episodes: 200
eval_deterministic: false   # the sampled policy is the one to select (docs/training.md)
checkpoint_freq: 500000
modes:                # overrides by --mode
  coordinator:
    n_envs: 16          # DummyVecEnv copies of uavsurv/SearchCoordinator-v0
    shaping:            # shaping is implemented for the shared mode only
      entropy: 0.0
      confirm: 0.0
