"""Standard IS-MPC baseline (Scianca et al., T-RO 2020): LIP MPC + whole-body tracking.

* :mod:`jis_gym.ismpc.lip_mpc`: the LIP IS-MPC (ZMP-velocity input, stability constraint
  with the anticipative tail, moving-box ZMP constraints), one small QP per axis;
* :mod:`jis_gym.ismpc.tracking`: acceleration-level whole-body kinematic tracking QP;
* :mod:`jis_gym.ismpc.controller`: :class:`IsMpc`, a drop-in for
  :class:`jis_gym.mpc.controller.JisMpc`.
"""

from jis_gym.ismpc.controller import IsMpc, IsMpcConfig
from jis_gym.ismpc.lip_mpc import LipMpc, LipQP, lip_transition, prediction_matrices
from jis_gym.ismpc.tracking import TrackingGains, TrackingWeights, WholeBodyTracker

__all__ = [
    "IsMpc",
    "IsMpcConfig",
    "LipMpc",
    "LipQP",
    "TrackingGains",
    "TrackingWeights",
    "WholeBodyTracker",
    "lip_transition",
    "prediction_matrices",
]
