"""Random pushes on the torso: the distribution an episode's pushes are drawn from."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from jis_gym.sim.simulator import Push

__all__ = ["PushDistribution"]


@dataclass(frozen=True, kw_only=True)
class PushDistribution:
    """Random pushes on the torso, drawn at every ``reset`` from the env's generator.

    Attributes:
        magnitude_n: ``(low, high)`` uniform force magnitude [N], ``0 <= low <= high``.
        angles_deg: directions the push may come from [deg] (0 front, 90 left, see
            :class:`jis_gym.sim.simulator.Push`), chosen uniformly; ``None``: uniform
            in ``[0, 360)``.
        window_s: ``(low, high)`` uniform start time [s].
        duration_s: ``(low, high)`` uniform duration [s], ``> 0``.
        count: number of push draws per episode, in [0, 20].
        probability: probability that each draw is applied, in [0, 1].
    """

    magnitude_n: tuple[float, float] = (20.0, 60.0)
    angles_deg: tuple[float, ...] | None = None
    window_s: tuple[float, float] = (1.0, 8.0)
    duration_s: tuple[float, float] = (0.1, 0.1)
    count: int = 1
    probability: float = 1.0

    def __post_init__(self) -> None:
        def check_pair(name: str, low_bound: float, strict: bool) -> None:
            pair = tuple(float(x) for x in getattr(self, name))
            if len(pair) != 2 or not all(math.isfinite(x) for x in pair):
                raise ValueError(f"pushes.{name} must be a finite (low, high) pair, got {pair}")
            lo, hi = pair
            if (lo <= low_bound if strict else lo < low_bound) or hi < lo:
                op = ">" if strict else ">="
                raise ValueError(
                    f"pushes.{name} must satisfy {low_bound} {op.replace('>', '<')} low <= high,"
                    f" got {pair}"
                )
            object.__setattr__(self, name, pair)

        check_pair("magnitude_n", 0.0, strict=False)
        check_pair("window_s", 0.0, strict=False)
        check_pair("duration_s", 0.0, strict=True)
        if self.angles_deg is not None:
            angles = tuple(float(a) for a in self.angles_deg)
            if not angles or not all(math.isfinite(a) for a in angles):
                raise ValueError(f"pushes.angles_deg must be finite angles or None, got {angles}")
            object.__setattr__(self, "angles_deg", angles)
        if not (isinstance(self.count, int) and 0 <= self.count <= 20):
            raise ValueError(f"pushes.count must be an integer in [0, 20], got {self.count!r}")
        if not 0.0 <= self.probability <= 1.0:
            raise ValueError(f"pushes.probability must be in [0, 1], got {self.probability}")

    def sample(self, rng: np.random.Generator) -> tuple[Push, ...]:
        """Draw the pushes of one episode (always the same number of random numbers)."""
        pushes = []
        for _ in range(self.count):
            apply, mag, ang, start, dur = rng.random(5)
            if self.angles_deg is None:
                angle = 360.0 * ang
            else:
                k = min(int(ang * len(self.angles_deg)), len(self.angles_deg) - 1)
                angle = self.angles_deg[k]
            if apply >= self.probability:
                continue
            lo, hi = self.magnitude_n
            w0, w1 = self.window_s
            d0, d1 = self.duration_s
            pushes.append(
                Push(angle_deg=float(angle), magnitude_n=float(lo + (hi - lo) * mag),
                     start_s=float(w0 + (w1 - w0) * start), duration_s=float(d0 + (d1 - d0) * dur))
            )  # fmt: skip
        return tuple(sorted(pushes, key=lambda p: p.start_s))
