# PPO on the push-recovery task (rl-zoo3's format: the env id, then its hyperparameters).
# Read by `jis-train --algo ppo` and by
#   python -m rl_zoo3.train --algo ppo --env jis_gym/HRP4PushRecovery-v3 \
#       --gym-packages jis_gym --conf-file training/ppo.yml
# The first entry is jis-train's default: v3 (pushes on a mixture of the paper's four gaits,
# whole plans and 1 s standing after them); v2 (without the standing) and v1 (the
# push-recovery gait alone, 10-s episodes) share its hyperparameters (a YAML anchor).
jis_gym/HRP4PushRecovery-v3: &ppo
  n_envs: 2
  n_timesteps: 100000
  policy: MlpPolicy
  normalize: true
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  # A small exploration noise: the policy starts as the base planner (zero residual)
  # and explores around it (std 0.37 of the action box).
  policy_kwargs:
    log_std_init: -1.0
    ortho_init: true
    net_arch:
      pi: [64, 64]
      vf: [128, 128]

jis_gym/HRP4PushRecovery-v2: *ppo

jis_gym/HRP4PushRecovery-v1: *ppo
