# PPO on jis_gym/HRP4Walk-v0 (residual footsteps). Read by training/train_ppo.py.
env_id: jis_gym/HRP4Walk-v0
env_kwargs:
  mode: residual
  gait: push-recovery
  pushes: random
  decision_period: 0.1
  max_adjustment_m: 0.1
max_episode_steps: 300
n_envs: 2
seed: 0
total_timesteps: 200000
ppo:
  policy: MlpPolicy
  n_steps: 256
  batch_size: 128
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
output: runs/ppo_hrp4walk
