"""Hyperparameter files of jis-train (rl-zoo3's format), shipped as ``jis_gym.hyperparams``."""
