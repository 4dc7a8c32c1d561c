"""The closed loop walks the same trajectory as the code it was optimised from.

A fingerprint of the 15-step standard gait (``jis-eval gait standard``: the CoM every 10th
control tick and at the last one) in both loop setups is stored in
``tests/data/standard_gait_com.npz``, recorded before the tick was made faster (issue 17).
A change that only makes the tick cheaper must reproduce it to :data:`TOLERANCE_M` (the
faster tick of issue 17 reproduces it to 6e-12 m in the paper setup and 5.4e-11 m in the
servo one: floating-point sums in another order, another orthonormal basis of the contact
null spaces, and daqp's active set warm started across joint-limit row changes); one that
changes the controller on purpose regenerates it::

    python tests/test_trajectory_equivalence.py --regenerate
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).parent / "data" / "standard_gait_com.npz"

#: Largest CoM difference allowed from the recorded run [m].
TOLERANCE_M = 1e-9

#: Every this many control ticks a CoM sample is kept.
STRIDE = 10

SETUPS = ("paper", "servo")


def standard_gait_com(setup: str) -> np.ndarray:
    """``(N, 3)`` CoM [m] of the standard gait in ``setup``, every tick of the run."""
    from jis_gym.evaluation.scenario import ScenarioConfig, run_scenario

    result = run_scenario(ScenarioConfig(gait="standard", setup=setup))
    return np.asarray(result.log.com, dtype=float)


def fingerprint(com: np.ndarray) -> np.ndarray:
    """The CoM every :data:`STRIDE` th tick and at the last tick, ``(M, 3)``."""
    return np.concatenate([com[::STRIDE], com[-1:]])


@pytest.mark.slow
@pytest.mark.parametrize("setup", SETUPS)
def test_standard_gait_com_reproduces_the_recorded_run(setup):
    recorded = np.load(DATA)
    com = standard_gait_com(setup)
    assert com.shape[0] == int(recorded[f"{setup}_ticks"]), "the run's length changed"
    difference = np.abs(fingerprint(com) - recorded[setup]).max()
    assert difference <= TOLERANCE_M, f"CoM differs by {difference:.3e} m from the recording"


def _regenerate() -> None:
    arrays = {}
    for setup in SETUPS:
        com = standard_gait_com(setup)
        arrays[setup] = fingerprint(com)
        arrays[f"{setup}_ticks"] = np.array(com.shape[0])
    DATA.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(DATA, **arrays)
    print(f"wrote {DATA} ({DATA.stat().st_size} bytes)")


if __name__ == "__main__":
    if sys.argv[1:] != ["--regenerate"]:
        sys.exit(f"usage: python {sys.argv[0]} --regenerate")
    import jis_gym  # noqa: F401 - headless MUJOCO_GL before mujoco loads

    _regenerate()
