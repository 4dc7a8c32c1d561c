"""ZMP references: the moving box (Section IV-A) and the anticipative tail (eq. 14-15).

Moving box
    A rectangle of fixed size ``zmp_box_m`` that coincides with the support footprint in
    single support and slides linearly from the previous footprint centre to the next one
    in double support: from the midpoint between the feet to the first support foot in the
    initial dummy double support, and from the last support foot back to the midpoint in
    the final one. Its centre is the piecewise-smooth ZMP reference ``x̃_z(t)``.

    The box keeps the world-axis orientation, so that the ZMP constraints (12) decouple
    along x and y. Walking straight this is exact; when turning, the box is still centred
    on the (rotated) footprint but axis-aligned. Footnote 3 of the paper notes that a
    constant orientation can then be kept "by slightly shrinking the box with respect to
    the footprint": choose ``zmp_box_m`` small enough that the axis-aligned box fits inside
    the rotated sole (for a box of side ``b`` and yaw ``ψ``, the rotated-square extent is
    ``b (|cos ψ| + |sin ψ|)``).

Anticipative tail
    The stability constraint (15) fixes the DCM at the end of the control horizon to

        x̃_u^{k+C} = η ∫_{t_{k+C}}^{∞} e^{-η(τ - t_{k+C})} x̃_z(τ) dτ                  (14)

    with ``x̃_z`` piecewise constant over the sampling intervals ``[t_{k+i}, t_{k+i+1})``
    for ``i = C .. H-1`` and equal to ``x̃_z^{k+H}`` after ``t_{k+H}``. Each interval
    contributes ``x̃_z^{k+i} (e^{-(i-C)ηδ} - e^{-(i-C+1)ηδ})`` and the constant tail
    ``e^{-(H-C)ηδ} x̃_z^{k+H}``, hence

        x̃_u^{k+C} = (1 - e^{-ηδ}) Σ_{i=C}^{H-1} e^{-(i-C)ηδ} x̃_z^{k+i} + e^{-(H-C)ηδ} x̃_z^{k+H}.

    The paper prints ``e^{-iηδ}`` inside the sum: that drops the factor ``e^{Cηδ}`` of the
    integration origin ``t_{k+C}``, and the weights would then not sum to one (the tail of a
    constant ZMP would not be that constant). The weights here sum to exactly one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numba
import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import ArrayLike, NDArray

from jis_gym.gait.config import GaitConfig
from jis_gym.gait.footsteps import EVENT_TOLERANCE_S, FootstepPlan, phase_at

__all__ = [
    "ZmpBounds",
    "ZmpPreview",
    "ZmpPreviewSample",
    "anticipative_tail",
    "anticipative_tails",
    "tail_weights",
    "zmp_bounds",
    "zmp_reference",
]


class ZmpBounds(NamedTuple):
    """Moving-box bounds at ``N`` times [m] (unpacks as ``x_min, x_max, y_min, y_max``)."""

    x_min: NDArray[np.float64]
    x_max: NDArray[np.float64]
    y_min: NDArray[np.float64]
    y_max: NDArray[np.float64]


def zmp_reference(plan: FootstepPlan, t: ArrayLike) -> NDArray[np.float64]:
    """Centre of the moving box, the ZMP reference ``x̃_z, ỹ_z`` (Section IV-A).

    Args:
        plan: The footstep plan.
        t: Times [s], shape ``(N,)``; before the start the centre is the initial midpoint,
            after the end the final midpoint.

    Returns:
        ``(N, 2)`` centres ``(x, y)`` [m].
    """
    phases = plan.phases
    t = np.asarray(t, dtype=float)
    centre = np.empty(t.shape + (2,))
    _moving_box_centre(
        t.reshape(-1), phases.start_s, phases.duration_s, phases.zmp_from_xy, phases.zmp_to_xy,
        EVENT_TOLERANCE_S, centre.reshape(-1, 2),
    )  # fmt: skip
    return centre


@numba.njit(cache=True)
def _moving_box_centre(
    t, start_s, duration_s, zmp_from, zmp_to, tolerance, centre
):  # pragma: no cover - compiled
    """:func:`zmp_reference` time by time (compiled: the preview samples it every tick).

    The phase at each time (:meth:`FootstepPlan.phase_progress`: the last one started by
    ``t`` to ``tolerance``, the fraction of it elapsed, in ``[0, 1]``) and the centre
    interpolated linearly across it. ``centre``: ``(N, 2)`` output.
    """
    for n in range(t.shape[0]):
        index = phase_at(t[n] + tolerance, start_s)
        fraction = min(max((t[n] - start_s[index]) / duration_s[index], 0.0), 1.0)
        for a in range(2):
            start = zmp_from[index, a]
            centre[n, a] = start + fraction * (zmp_to[index, a] - start)


def _bounds_from_centre(centre: NDArray[np.float64], box_m: tuple[float, float]) -> ZmpBounds:
    """The box of size ``box_m`` around ``centre`` (``(N, 2)``)."""
    half_x, half_y = 0.5 * box_m[0], 0.5 * box_m[1]
    x, y = centre[..., 0], centre[..., 1]
    return ZmpBounds(x - half_x, x + half_x, y - half_y, y + half_y)


def zmp_bounds(plan: FootstepPlan, t: ArrayLike) -> ZmpBounds:
    """Moving-box ZMP bounds (Section IV-A, the bounds of constraint (12)).

    Args:
        plan: The footstep plan (its ``config.zmp_box_m`` sets the box size).
        t: Times [s], shape ``(N,)``.

    Returns:
        :class:`ZmpBounds` of arrays of shape ``(N,)`` [m].
    """
    return _bounds_from_centre(zmp_reference(plan, t), plan.config.zmp_box_m)


def tail_weights(num_intervals: int, eta: float, delta_t: float) -> NDArray[np.float64]:
    """Weights of the anticipative tail (eq. 14-15), summing to one.

    Args:
        num_intervals: ``H - C``, the number of sampling intervals of the tail, ``>= 0``.
        eta: LIP natural frequency ``η = sqrt(g / z_c)`` [1/s].
        delta_t: Sampling time ``δ`` [s].

    Returns:
        ``(H - C + 1,)`` weights: ``(1 - e^{-ηδ}) e^{-mηδ}`` for ``m = 0 .. H-C-1`` (the
        samples ``x̃_z^{k+C+m}``), then ``e^{-(H-C)ηδ}`` for ``x̃_z^{k+H}``.
    """
    if num_intervals < 0:
        raise ValueError(f"num_intervals (H - C) must be >= 0, got {num_intervals}")
    if not (eta > 0.0 and delta_t > 0.0):
        raise ValueError(f"eta and delta_t must be positive, got {eta}, {delta_t}")
    decay = np.exp(-eta * delta_t)
    weights = decay ** np.arange(num_intervals + 1, dtype=float)
    weights[:-1] *= 1.0 - decay
    return weights


def anticipative_tail(z_ref: ArrayLike, eta: float, delta_t: float) -> NDArray[np.float64]:
    """Anticipative tail ``x̃_u^{k+C}`` (eq. 14-15) from ZMP reference samples.

    Args:
        z_ref: ``(..., H - C + 1)`` samples ``x̃_z^{k+C}, ..., x̃_z^{k+H}`` [m] along the
            last axis.
        eta: LIP natural frequency ``η`` [1/s].
        delta_t: Sampling time ``δ`` [s].

    Returns:
        ``(...)`` tails [m].
    """
    z_ref = np.asarray(z_ref, dtype=float)
    return z_ref @ tail_weights(z_ref.shape[-1] - 1, eta, delta_t)


def anticipative_tails(
    z_samples: ArrayLike,
    eta: float,
    delta_t: float,
    *,
    control_steps: int,
    preview_steps: int,
    count: int,
) -> NDArray[np.float64]:
    """Anticipative tails for ``count`` consecutive start indices in one product.

    From samples ``x̃_z^{k}, ..., x̃_z^{k+P-1}``, returns ``x̃_u^{k+s+C}`` for
    ``s = 0 .. count-1``: a sliding window of length ``H - C + 1`` starting at sample
    ``s + C``, times the weights of :func:`tail_weights`.

    Args:
        z_samples: ``(..., P)`` ZMP reference samples [m], time along the last axis, with
            ``P >= count + H``.
        eta: LIP natural frequency ``η`` [1/s].
        delta_t: Sampling time ``δ`` [s].
        control_steps: ``C``.
        preview_steps: ``H > C``.
        count: Number of tails, ``>= 1``.

    Returns:
        ``(..., count)`` tails [m].
    """
    z_samples = np.asarray(z_samples, dtype=float)
    window = preview_steps - control_steps + 1
    needed = count + preview_steps
    if z_samples.shape[-1] < needed:
        raise ValueError(
            f"z_samples needs at least count + H = {needed} samples, got {z_samples.shape[-1]}"
        )
    windows = sliding_window_view(z_samples, window, axis=-1)
    selected = windows[..., control_steps : control_steps + count, :]
    return selected @ tail_weights(window - 1, eta, delta_t)


class ZmpPreviewSample(NamedTuple):
    """Everything the MPC needs from the ZMP references at one tick ``t_k``.

    With ``P = C + H + 1`` samples at ``t_{k+j} = t_k + j δ``, ``j = 0 .. C+H``:

    Attributes:
        times_s: ``(P,)`` sample times [s].
        centre: ``(P, 2)`` box centres ``x̃_z, ỹ_z`` [m].
        tails: ``(C + 1, 2)`` anticipative tails: row ``s`` is ``(x̃_u, ỹ_u)^{k+s+C}`` [m];
            row 0 is the target of (15), rows 1..C serve the feasibility-region centre
            ``f̃^i``, ``i = k+1 .. k+C`` (Section VI-B).
        box_m: ``(x, y)`` size of the moving box [m] (the plan's ``zmp_box_m``).
    """

    times_s: NDArray[np.float64]
    centre: NDArray[np.float64]
    tails: NDArray[np.float64]
    box_m: tuple[float, float]

    @property
    def bounds(self) -> ZmpBounds:
        """Moving-box bounds, arrays ``(P,)`` [m]; the first ``C`` are those of (12)
        (formed on access: JIS-MPC's tick reads the centres only)."""
        return _bounds_from_centre(self.centre, self.box_m)


@dataclass(frozen=True)
class ZmpPreview:
    """Samples the ZMP references over the MPC horizons at each tick.

    The sample offsets and the tail weights are computed once; each call does one phase
    lookup for all ``P = C + H + 1`` samples and one matrix product for the ``C + 1``
    tails. (The paper asks for ``P >= C + H`` bound samples; the tail of the last
    control-horizon index ``k + C`` reaches ``x̃_z^{k+C+H}``, hence one more sample.)

    Attributes:
        eta: LIP natural frequency ``η = sqrt(g / z_c)`` [1/s].
        delta_t_s: Prediction sampling time ``δ_t`` [s] (0.1 in the paper).
        control_steps: ``C`` (10 in the paper).
        preview_steps: ``H`` (20 in the paper).
    """

    eta: float
    delta_t_s: float = 0.1
    control_steps: int = 10
    preview_steps: int = 20
    _offsets_s: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _tail_weights: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _windows: NDArray[np.int64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Validate the horizons and precompute the sample offsets and tail weights."""
        if not self.eta > 0.0:
            raise ValueError(f"eta must be > 0, got {self.eta}")
        if not self.delta_t_s > 0.0:
            raise ValueError(f"delta_t_s must be > 0, got {self.delta_t_s}")
        if not 1 <= self.control_steps < self.preview_steps:
            raise ValueError(
                "need 1 <= control_steps < preview_steps, got "
                f"C = {self.control_steps}, H = {self.preview_steps}"
            )
        offsets = self.delta_t_s * np.arange(self.num_samples, dtype=float)
        offsets.setflags(write=False)
        object.__setattr__(self, "_offsets_s", offsets)
        weights = tail_weights(self.preview_steps - self.control_steps, self.eta, self.delta_t_s)
        weights.setflags(write=False)
        object.__setattr__(self, "_tail_weights", weights)
        c, h = self.control_steps, self.preview_steps
        windows = np.arange(c, 2 * c + 1)[:, None] + np.arange(h - c + 1)[None, :]
        windows.setflags(write=False)
        object.__setattr__(self, "_windows", windows)

    @classmethod
    def from_config(
        cls,
        config: GaitConfig,
        *,
        delta_t_s: float = 0.1,
        control_steps: int = 10,
        preview_steps: int = 20,
    ) -> ZmpPreview:
        """A preview with ``η`` from the desired CoM height of ``config``."""
        return cls(
            eta=config.eta_rps,
            delta_t_s=delta_t_s,
            control_steps=control_steps,
            preview_steps=preview_steps,
        )

    @property
    def num_samples(self) -> int:
        """``P = C + H + 1``, the number of samples per tick."""
        return self.control_steps + self.preview_steps + 1

    def __call__(self, plan: FootstepPlan, t_k: float) -> ZmpPreviewSample:
        """Sample bounds, centres and tails for the tick at time ``t_k`` [s]."""
        times = t_k + self._offsets_s
        centre = zmp_reference(plan, times)
        # Windows of H - C + 1 samples starting at j = C .. 2C: shape (C + 1, 2, H - C + 1)
        # (gathered by index: sliding_window_view costs ~40 us per call).
        windows = centre[self._windows].transpose(0, 2, 1)
        tails = windows @ self._tail_weights
        return ZmpPreviewSample(
            times_s=times, centre=centre, tails=tails, box_m=plan.config.zmp_box_m
        )
