# One learned coordinator for every grid, team and link, the price-2-with-evidence variant
# (docs/training.md, "A price of 2 and the belief as evidence: three seeds"):
# search_general_cell_rank.yaml with three changes, each written before its runs:
#   * penalty_false 2 in the training env (an error costs 3 against a correct declaration
#     instead of 2); evaluation always scores with the env's own reward;
#   * shaping.confirm 0 (the potential that credits progress towards theta+ also credits the
#     follow-ups of false alarms);
#   * belief: evidence -- the belief channel as the log-odds over theta+'s, clipped to [-1, 1],
#     so that a cell one positive reading from theta+ (a "last-chance" cell, where the errors
#     come from) reads 0.98 against 0.65 one reading lower, instead of P 0.989 against 0.953.
# The runs were made as --set overrides of the cell-rank config; a test checks that this file
# is the same. One command per seed (S = 0, 1, 2 there):
#     python -m training.train --config training/configs/search_general_priced2_evidence.yaml \
#         --seed S --out runs/priced2_evidence_sS --set torch_threads=1
env: search
mode: shared
algo: mappo
critic: set
total_timesteps: 2000000000
time_limit_minutes: 50   # of MAPPO, after the cloning: under 60 minutes for the whole command
seed: 0
n_envs: 384            # unused with a mix: each component has its own n_envs (384 in all)
env_kwargs:            # shared by the components (goal 1's sensor and merging)
  grid_shape: [8, 8]
  n_uavs: 2
  n_targets: 1
  p: 0.9
  q: 0.2
  comm_range: .inf
  merge: bu
  comm_topology: uav
  start: ground_station
  penalty_false: 2.0     # the training reward's price of a false declaration (env: 1)
mix:
  - {grid_shape: [8, 8], n_uavs: 2, n_envs: 48}
  - {grid_shape: [8, 8], n_uavs: 3, comm_range: 2, packet_loss: 0.1, n_envs: 48}
  - {grid_shape: [10, 10], n_uavs: 3, packet_loss: 0.2, n_envs: 48}
  - {grid_shape: [10, 10], n_uavs: 6, comm_range: 4, n_envs: 32}
  - {grid_shape: [12, 12], n_uavs: 4, comm_range: 3, packet_loss: 0.3, n_envs: 32}
  - {grid_shape: [12, 12], n_uavs: 6, packet_loss: 0.1, n_envs: 32}
  - {grid_shape: [14, 14], n_uavs: 5, comm_range: 4, n_envs: 40}
  - {grid_shape: [14, 14], n_uavs: 8, packet_loss: 0.3, n_envs: 32}
  - {grid_shape: [16, 16], n_uavs: 6, comm_range: 3, packet_loss: 0.1, n_envs: 40}
  - {grid_shape: [16, 16], n_uavs: 7, n_envs: 32}
obs_features: ego
ego_window: 11
agent_id: ranked_token
cell_rank: true
belief: evidence       # log-odds over theta+'s (training/features.py)
shaping:
  entropy: 1.0
  confirm: 0.0
imitation:
  expert: DDI
  episodes: 1000          # 100 per component
  epochs: 10
  batch_size: 1024
  learning_rate: 0.001
  value_coef: 0.0         # the set critic needs whole teams; the cloning trains the actor
  loss_coef: 0.5
  fade_timesteps: 4000000
  steps_per_rollout: 4
algos:
  mappo:
    algo_kwargs:
      lr: 0.0003
      gamma: 0.99
      lmbda: 0.95
      clip_epsilon: 0.2
      entropy_coef: 0.001
      critic_coef: 0.5
      loss_critic_type: l2
      num_epochs: 2
      minibatch_size: 3072      # frames, split over the components by their episodes
      frames_per_batch: 12288   # 384 episodes x 32 steps
      share_param_critic: true
      normalize_advantage: true
      clip_grad_norm: true
      clip_grad_val: 0.5
      final_temperature: 0.25
policy_kwargs:
  net_arch: [128, 128]
  activation_fn: tanh
eval_freq: 5000000
eval_episodes: 20       # per component
eval_deterministic: true
checkpoint_freq: 20000000
torch_threads: 2
