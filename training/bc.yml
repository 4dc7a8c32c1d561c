# Behaviour cloning of searched demonstrations (jis-train --algo bc; not an rl-zoo3 algorithm,
# but the same layout: the env id, then the settings). For each of n_episodes episodes of
# the task (its gaits, its random pushes), the zero residual is walked; where it falls, the
# 26 constant actions of {-1, 0, 1}^3 are tried from a snapshot taken when the push becomes
# visible, each held for hold_s, until one walks the episode to its end. An MLP is fitted to
# what was found (jis_gym/training/cloning.py). n_envs: the search's worker processes.
# refine_episodes: a second round on as many further episodes, searched where the first
# fit (policy_round0) falls, from its own state with the zero action tried first, then a
# fit on both rounds (refine_rounds: DAgger iterations of it, default 1). 500 were tried
# and not kept: a better grid, but the unpushed
# standard and long-step gaits fell (docs/deviations.md §15). cloning.members: networks
# fitted from seeds seed, seed + 1, ... on the same samples; the policy acts with the mean
# of their actions. Each runs 50 epochs and keeps the last (select: last): the validation
# loss is flat within its noise, and its argmin fell on epochs 1-4 here (§15).
jis_gym/HRP4PushRecovery-v3: &bc
  n_episodes: 1000
  refine_episodes: 0
  n_envs: 2
  search:
    hold_s: 1.0
    react_s: 0.05
    min_fall_s: 0.4
  cloning:
    hidden: [256, 256]
    epochs: 50
    batch_size: 512
    learning_rate: 1.0e-3
    weight_decay: 1.0e-5
    react_weight: 0.5
    masked: [previous_action, residual]
    validation_fraction: 0.2
    patience: 50
    select: last
    members: 5

jis_gym/HRP4PushRecovery-v2: *bc
