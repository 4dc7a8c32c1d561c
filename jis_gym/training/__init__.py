"""Training of footstep-residual policies (``jis-train``) and the pickle-free policy files."""

from jis_gym.training.policy import Policy, export_policy, shipped_policy_path

__all__ = ["Policy", "export_policy", "shipped_policy_path"]
