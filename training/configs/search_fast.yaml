# Goal 1's set-up (search 8x8, A = 2, B = 1, p = 0.9, q = 0.2, unlimited range, BU merging, start
# at the ground station; search_goal1*.yaml) for the batched TorchRL trainer (training/batched_ppo.py):
# MAPPO (or --algo ippo), 512 episodes x 32 steps per iteration, an MLP 64-64 on the flat
# observation + agent index (322 inputs), behaviour cloning of DDI first. To be tuned so that a
# 3-minute run beats DDI. Hyper-parameter names are BenchMARL's (frames = episode-steps; a
# minibatch of 2,048 frames is 4,096 agent-steps). One command per seed:
#     python -m training.train --config training/configs/search_fast.yaml --seed S \
#         --out runs/fast_sS
env: search
mode: shared
algo: mappo
total_timesteps: 100000000
time_limit_minutes: 3
seed: 0
n_envs: 512           # episodes stepped together (batch size of the TorchRL env)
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
obs_features: flat
agent_id: true
shaping:
  entropy: 1.0
  confirm: 0.5
imitation:
  expert: DDI
  episodes: 200         # ~21k (observation, move) pairs on the training seeds seed, seed+1, ...
  epochs: 10
  batch_size: 512
  learning_rate: 0.001
  value_coef: 0.5
  loss_coef: 0.5
  fade_timesteps: 1500000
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
      num_epochs: 4
      minibatch_size: 2048      # frames
      frames_per_batch: 16384   # 512 episodes x 32 steps
      share_param_critic: true
      normalize_advantage: true
      clip_grad_norm: true
      clip_grad_val: 0.5
  ippo:
    algo_kwargs:
      lr: 0.0003
      gamma: 0.99
      lmbda: 0.95
      clip_epsilon: 0.2
      entropy_coef: 0.001
      critic_coef: 0.5
      loss_critic_type: l2
      num_epochs: 4
      minibatch_size: 2048
      frames_per_batch: 16384
      share_param_critic: true
      normalize_advantage: true
      clip_grad_norm: true
      clip_grad_val: 0.5
policy_kwargs:
  net_arch: [64, 64]
  activation_fn: tanh
eval_freq: 500000
eval_episodes: 200
eval_deterministic: false
checkpoint_freq: 2000000
torch_threads: 1
