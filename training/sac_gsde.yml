# SAC with generalised state-dependent exploration (gSDE, Raffin et al. 2021), rl-zoo3's
# format: jis-train --algo sac --conf-file training/sac_gsde.yml
# The exploration noise is a function of the state whose parameters are drawn once per
# rollout of train_freq steps, so an explored residual holds its direction over 6.4 s of
# walking instead of changing every 0.1-s decision (with train_freq 1 SB3 would redraw it
# every step). gradient_steps = train_freq keeps sac.yml's one update per vector step.
jis_gym/HRP4PushRecovery-v3:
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
  train_freq: 64
  gradient_steps: 64
  use_sde: true
  ent_coef: auto
  policy_kwargs:
    net_arch: [256, 256]
