# Goal 1's set-up (search 8x8, A = 2, B = 1, p = 0.9, q = 0.2, unlimited range, BU merging, start
# at the ground station; search_goal1*.yaml) for the batched TorchRL trainer (training/batched_ppo.py):
# MAPPO (or --algo ippo), 512 episodes x 32 steps per iteration, an MLP 64-64 on the UAV's maps
# in a 9 x 9 window centred on its cell + its cell + agent index (409 inputs), behaviour cloning
# of DDI (500 episodes, ~17 s) first, then 2.5 minutes of MAPPO: the whole command takes under 3
# minutes. Chosen on the periodic evaluations (seeds 10**9 ...; docs/training.md, "Batched
# MAPPO/IPPO"): the flat observation cloned DDI at 76 % (search time 202 after cloning; 153 after
# a minute of PPO), the ego window at 86 % (55); a 9 x 9 window cloned as well as the whole-grid
# 15 x 15 one at a third of the inputs; in one run each, 2 epochs of 4,096 frames reached the same
# search time per minute as 4 of 2,048, at 1.7x the agent-steps/s. Names are BenchMARL's (frames =
# episode-steps; a minibatch of 4,096 frames is 8,192 agent-steps). One command per seed:
#     python -m training.train --config training/configs/search_fast.yaml --seed S \
#         --out runs/fast_sS
env: search
mode: shared
algo: mappo
total_timesteps: 100000000
time_limit_minutes: 2.5   # of MAPPO, after the cloning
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
obs_features: ego
ego_window: 9
agent_id: true
shaping:
  entropy: 1.0
  confirm: 0.5
imitation:
  expert: DDI
  episodes: 500         # ~52k (observation, move) pairs on the training seeds seed, seed+1, ...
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
      num_epochs: 2
      minibatch_size: 4096      # frames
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
      num_epochs: 2
      minibatch_size: 4096
      frames_per_batch: 16384
      share_param_critic: true
      normalize_advantage: true
      clip_grad_norm: true
      clip_grad_val: 0.5
  # SB3's MaskablePPO on the same inputs, network and cloning (--algo maskable_ppo; goal 1's
  # settings, search_goal1.yaml): the reference of the learning curves in docs/training.md.
  maskable_ppo:
    n_envs: 32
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
  net_arch: [64, 64]
  activation_fn: tanh
eval_freq: 500000
eval_episodes: 200
eval_deterministic: false
checkpoint_freq: 2000000
torch_threads: 2      # this machine's two cores (the env steps between the updates)
