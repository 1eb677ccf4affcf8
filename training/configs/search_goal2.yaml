# Learned coordinators (docs/training.md), goal 2: search 10x10, A = 3 (the thesis's Fig. 5.6 set-up, the preset fig5_6: p = 0.9,
# q = 0.2, theta+ = 0.99, the UAVs and the ground station at (0, 0), r = 14), learned policy
# faster than CS and CCT (aim: DDI). As goal 1: MaskablePPO warm-started by behaviour cloning of
# DDI, then PPO with a fading imitation loss. A = 4: --set env_kwargs.n_uavs=4.
# One command per seed: python -m training.train --config training/configs/search_goal2.yaml \
#     --seed S --out runs/goal2_sS
env: search
mode: shared
algo: maskable_ppo
total_timesteps: 20000000
time_limit_minutes: 12   # this session's budget per run (the issue allows 60)
seed: 0
n_envs: 32            # episodes; 64 SB3 rows
env_kwargs:
  scenario: fig5_6      # 10x10, p 0.9, q 0.2, theta+ 0.99, ground station (0, 0), r = 14
  n_uavs: 3
  merge: bu
  comm_topology: uav    # as DDI, the expert (CS links UAVs too; CCT goes through the station)
obs_features: ego
agent_id: true
critic: local
shaping:
  entropy: 1.0
  confirm: 0.5
imitation:
  expert: DDI           # behaviour cloning of DDI's moves (its own random stream per episode)
  episodes: 600         # ~100k (observation, move) pairs on the training seeds seed, seed+1, ...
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
