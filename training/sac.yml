# SAC on the push-recovery task (rl-zoo3's format), for sample efficiency: one gradient
# step per env step, the replay buffer kept in the checkpoints.
# The first entry is jis-train's default: v3 (pushes on a mixture of the paper's four gaits,
# whole plans and 1 s standing after them). v2 (without the standing) is the shipped
# policy's task, v1 (the push-recovery gait alone, 10-s episodes) the first one's; all three
# share the same hyperparameters (a YAML anchor and merge keys).
jis_gym/HRP4PushRecovery-v3: &sac
  n_envs: 2
  n_timesteps: 150000
  policy: MlpPolicy
  normalize: true
  learning_rate: 3.0e-4
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.98
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs:
    net_arch: [256, 256]

jis_gym/HRP4PushRecovery-v2: *sac

jis_gym/HRP4PushRecovery-v1:
  <<: *sac
  n_timesteps: 100000
