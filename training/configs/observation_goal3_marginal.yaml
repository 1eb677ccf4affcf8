# Learned coordinators (docs/training.md), goal 3: observation, quad-tree depth eps = 4, A = 2, B = 6, alpha = 0.5, E = 1000:
# g above the marginal-gain planner (quadtree-greedy-marginal, 0.642). MaskablePPO warm-started
# by behaviour cloning of that planner (training/imitation.py), then PPO with a fading
# imitation loss, on the "marginal" features (what that planner computes, from each UAV's own
# observation). One command per seed:
#     python -m training.train --config training/configs/observation_goal3_marginal.yaml --seed S \
#         --out runs/goal3m_sS
env: observation
mode: shared
algo: maskable_ppo
total_timesteps: 20000000
time_limit_minutes: 30   # per run (the issue allows 60)
seed: 0
n_envs: 16            # episodes; 32 SB3 rows
env_kwargs:
  depth: 4
  n_uavs: 2
  n_targets: 6
  alpha: 0.5
obs_features: marginal   # the planner's per-move quantities (training/features.py)
agent_id: true
critic: local
imitation:
  expert: quadtree-greedy-marginal
  episodes: 20          # 1000 steps x 2 UAVs each: ~40k (observation, move) pairs
  epochs: 10
  batch_size: 512
  learning_rate: 0.001
  value_coef: 0.002     # returns of g_t ~ 0.6 per step are ~60 at gamma 0.99: keep the value
  loss_coef: 0.5        # error from swamping the cross-entropy under the gradient clipping
  fade_timesteps: 2000000
  steps_per_rollout: 4
algos:
  maskable_ppo:
    algo_kwargs:
      n_steps: 256
      batch_size: 2048
      n_epochs: 4
      learning_rate: 0.0001
      gamma: 0.99
      gae_lambda: 0.95
      ent_coef: 0.001
policy_kwargs:
  net_arch: [256, 256]
eval_freq: 250000
eval_episodes: 32
eval_deterministic: true
checkpoint_freq: 1000000
