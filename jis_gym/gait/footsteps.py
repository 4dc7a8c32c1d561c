"""Footstep plans: where and when each foot is placed.

A plan is the time-ordered sequence of footprints (paper Section VII, "Reference
trajectories"): the two initial footprints, then one footprint per swing. Indices are
fixed by this convention:

* ``footsteps[0]``: initial footprint of the *first swing foot* (the left one with the
  default ``first_support="right"``);
* ``footsteps[1]``: initial footprint of the *first support foot*;
* ``footsteps[s + 2]``: footprint placed by swing ``s`` (``s = 0 .. num_swings - 1``).

So swing ``s`` lifts the foot off ``footsteps[s]``, lands it on ``footsteps[s + 2]``, and
``footsteps[s + 1]`` supports the robot meanwhile; feet alternate along the sequence.

Timing of a :class:`Footstep` (all in seconds, absolute time):

* ``t_start``: lift-off of the foot that moves to this footprint (start of its swing);
  for the two initial footprints, the plan start;
* ``t_land``: touch-down; the footprint is in contact from then on (``t_start == t_land``
  for the initial footprints);
* ``t_end_support``: lift-off of the same foot towards its next footprint, i.e. the
  ``t_start`` of ``footsteps[index + 2]``; ``inf`` for the two final footprints.

The plan is a chain of phases, each of which is a single support (one swing) or a double
support (the moving ZMP box slides from one footprint to the next, Section IV-A)::

    phase 0          initial double support ("dummy step"): midpoint -> footsteps[1]
    phase 2 s + 1    single support of swing s on footsteps[s + 1]
    phase 2 s + 2    double support after swing s:           footsteps[s + 1] -> footsteps[s + 2]
                     (after the last swing: final double support, footsteps[-2] -> midpoint)
    phase 2 S + 1    standing still after ``end_time`` (S = num_swings), held forever

Before the plan start every query returns the initial state (phase 0 at its start), and
after ``end_time`` it returns the final standing state. Every query is vectorised over an
array of times ``t`` of any shape (written ``(N,)`` below): a ``searchsorted`` on the phase
boundaries followed by fancy indexing of precomputed per-phase tables.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from jis_gym.gait.config import Foot, GaitConfig, other_foot

__all__ = [
    "FOOT_ORDER",
    "Footstep",
    "SwingRedirect",
    "FootstepPlan",
    "PhaseTable",
    "plan_from_velocity",
    "wrap_angle",
]

#: An instant this close before an event [s] is read as the event: the simulator's clock
#: accumulates rounding (1.0999999999999985 s after 110 ticks of 0.01 s), so without it a
#: prediction sample that falls on a lift-off or touch-down read the phase before it on
#: one tick in ten. Far below any control period.
EVENT_TOLERANCE_S = 1e-6

#: Order of the feet in every per-foot array (e.g. the columns of ``contact_flags``).
FOOT_ORDER: tuple[Foot, Foot] = ("left", "right")


def wrap_angle(angle_rad: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles to ``[-π, π)`` [rad]."""
    return (np.asarray(angle_rad, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


@numba.njit(cache=True)
def phase_at(t_event, start_s):  # pragma: no cover - compiled
    """The last phase whose start is at most ``t_event`` (0 before the first), for phase
    starts ``start_s`` in increasing order (compiled; callable from other kernels)."""
    last = start_s.shape[0] - 1
    k = 0
    while k < last and start_s[k + 1] <= t_event:
        k += 1
    return k


@numba.njit(cache=True)
def _phase_index(t, start_s, tolerance, index):  # pragma: no cover - compiled
    """:meth:`FootstepPlan.phase_index` of the times ``t`` ``(N,)`` into ``index`` ``(N,)``
    (compiled: every contact query of the controller reads it)."""
    for n in range(t.shape[0]):
        index[n] = phase_at(t[n] + tolerance, start_s)


def _foot_column(foot: Foot) -> int:
    """Column of ``foot`` in per-foot arrays (0 = left, 1 = right)."""
    if foot not in FOOT_ORDER:
        raise ValueError(f"foot must be 'left' or 'right', got {foot!r}")
    return FOOT_ORDER.index(foot)


def _readonly(array: NDArray) -> NDArray:
    """Mark ``array`` read-only so that a frozen plan stays immutable."""
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class SwingRedirect:
    """Where a swing was redirected, so that its reference stays continuous.

    A swing whose landing footprint or touch-down time changes while it is in progress
    would see its reference jump to the new path (by the fraction of the swing done times
    the shift). Instead, at the redirection time ``t_s`` the difference between the
    reference the foot was following and the new path's, ``e`` (and its rate ``ė``), is
    kept and blended out over the rest of the swing by a cubic Hermite term that reaches
    zero with zero rate at the touch-down (:func:`jis_gym.gait.swing.redirect_swing`).

    Attributes:
        t_s: redirection time [s].
        offset: ``e`` at ``t_s``: ``(x, y, z, yaw)`` [m, m, m, rad].
        rate: ``ė`` at ``t_s``: ``(ẋ, ẏ, ż, ψ̇)`` [m/s, m/s, m/s, rad/s].
    """

    t_s: float
    offset: tuple[float, float, float, float]
    rate: tuple[float, float, float, float]

    def __post_init__(self) -> None:
        offset = tuple(float(x) for x in self.offset)
        rate = tuple(float(x) for x in self.rate)
        if len(offset) != 4 or len(rate) != 4:
            raise ValueError("SwingRedirect.offset and .rate must have 4 entries (x, y, z, yaw)")
        if not all(math.isfinite(x) for x in (*offset, *rate, float(self.t_s))):
            raise ValueError(f"SwingRedirect must be finite, got {self!r}")
        object.__setattr__(self, "t_s", float(self.t_s))
        object.__setattr__(self, "offset", offset)
        object.__setattr__(self, "rate", rate)


@dataclass(frozen=True)
class Footstep:
    """One footprint of a plan: the pose of the sole frame while it is in contact.

    Attributes:
        position: Sole-frame position ``(x, y, z)`` in the world frame [m].
        yaw: Sole-frame yaw about the world z axis [rad].
        foot: Which foot, ``"left"`` or ``"right"``.
        t_start: Lift-off of the swing that brings the foot here [s] (the plan start for
            the initial footprints).
        t_land: Touch-down on this footprint [s]; contact starts here.
        t_end_support: Lift-off of the same foot towards its next footprint [s]; contact
            ends here (``inf`` for the final footprints).
        redirect: set when the swing towards this footprint was redirected in flight
            (:class:`SwingRedirect`); ``None`` for a swing that follows its path.
    """

    position: tuple[float, float, float]
    yaw: float
    foot: Foot
    t_start: float
    t_land: float
    t_end_support: float = math.inf
    redirect: SwingRedirect | None = None

    def __post_init__(self) -> None:
        """Normalise the position to floats and check the timing order."""
        position = tuple(float(c) for c in self.position)
        if len(position) != 3:
            raise ValueError(f"position must be (x, y, z), got {self.position!r}")
        object.__setattr__(self, "position", position)
        object.__setattr__(self, "yaw", float(self.yaw))
        _foot_column(self.foot)
        if not (self.t_start <= self.t_land <= self.t_end_support):
            raise ValueError(
                "footstep timing must satisfy t_start <= t_land <= t_end_support, got "
                f"{self.t_start}, {self.t_land}, {self.t_end_support}"
            )

    @property
    def xy(self) -> NDArray[np.float64]:
        """Horizontal position ``(x, y)`` [m]: the centre of the footprint."""
        return np.array(self.position[:2])

    @property
    def swing_duration_s(self) -> float:
        """Duration of the swing towards this footprint [s] (0 for initial footprints)."""
        return self.t_land - self.t_start


@dataclass(frozen=True)
class PhaseTable:
    """Per-phase data of a plan, the lookup tables behind every time query.

    With ``K = 2 · num_swings + 2`` phases, each array has ``K`` rows.

    Attributes:
        start_s: Phase start times [s], increasing.
        duration_s: Phase durations [s]; ``inf`` for the final standing phase.
        double_support: Whether both feet are in contact.
        contact: ``(K, 2)`` contact flags, columns left, right.
        swing_target: Index of the footprint the swing foot moves to, -1 in double support.
        zmp_from_xy: ``(K, 2)`` moving-box centre at the phase start [m].
        zmp_to_xy: ``(K, 2)`` moving-box centre at the phase end [m].
    """

    start_s: NDArray[np.float64]
    duration_s: NDArray[np.float64]
    double_support: NDArray[np.bool_]
    contact: NDArray[np.bool_]
    swing_target: NDArray[np.int64]
    zmp_from_xy: NDArray[np.float64]
    zmp_to_xy: NDArray[np.float64]


def _support_table(phases: PhaseTable) -> NDArray[np.bool_]:
    """Per phase, the support foot (see :meth:`FootstepPlan.support_flags`)."""
    contact, double = phases.contact, phases.double_support
    support = contact.copy()
    last = len(contact) - 1
    for p in np.flatnonzero(double[:last]):  # the final (standing) phase keeps both feet
        neighbour = p - 1 if p > 0 and not double[p - 1] else p + 1
        if not double[neighbour]:
            support[p] = contact[neighbour]
    return support


def _build_phase_table(
    footsteps: Sequence[Footstep], final_double_support_s: float, box_offset_m: float = 0.0
) -> PhaseTable:
    """Chain the phases of a footstep sequence (see the module docstring); the box centre
    of a footprint lies ``box_offset_m`` outward of its sole frame, in its frame."""
    num_swings = len(footsteps) - 2
    xy = np.array([step.position[:2] for step in footsteps])
    if box_offset_m != 0.0:  # outward: +y of a left sole's frame, -y of a right one's
        yaw = np.array([step.yaw for step in footsteps])
        side = np.array([1.0 if step.foot == "left" else -1.0 for step in footsteps])
        xy = xy + (box_offset_m * side)[:, None] * np.column_stack((-np.sin(yaw), np.cos(yaw)))
    midpoint_start = 0.5 * (xy[0] + xy[1])
    midpoint_end = 0.5 * (xy[-2] + xy[-1])
    t_plan = footsteps[0].t_land

    start, double, target, zmp_from, zmp_to = [t_plan], [True], [-1], [midpoint_start], [xy[1]]
    contact = [(True, True)]
    for s in range(num_swings):
        landing = footsteps[s + 2]
        swing_column = _foot_column(landing.foot)
        stance = [True, True]
        stance[swing_column] = False
        # Single support on footsteps[s + 1]: the box stays on the support foot.
        start.append(landing.t_start)
        double.append(False)
        target.append(s + 2)
        zmp_from.append(xy[s + 1])
        zmp_to.append(xy[s + 1])
        contact.append(tuple(stance))
        # Double support: the box slides to the new footprint (or, at the end, to the
        # midpoint between the final footprints).
        start.append(landing.t_land)
        double.append(True)
        target.append(-1)
        zmp_from.append(xy[s + 1])
        zmp_to.append(xy[s + 2] if s < num_swings - 1 else midpoint_end)
        contact.append((True, True))
    # Standing still after the end, held forever.
    start.append(footsteps[-1].t_land + final_double_support_s)
    double.append(True)
    target.append(-1)
    zmp_from.append(midpoint_end)
    zmp_to.append(midpoint_end)
    contact.append((True, True))

    start_s = np.array(start, dtype=float)
    duration_s = np.append(np.diff(start_s), np.inf)
    if np.any(duration_s <= 0.0):
        raise ValueError("footstep timing must give phases of positive duration")
    return PhaseTable(
        start_s=_readonly(start_s),
        duration_s=_readonly(duration_s),
        double_support=_readonly(np.array(double, dtype=bool)),
        contact=_readonly(np.array(contact, dtype=bool)),
        swing_target=_readonly(np.array(target, dtype=np.int64)),
        zmp_from_xy=_readonly(np.array(zmp_from, dtype=float)),
        zmp_to_xy=_readonly(np.array(zmp_to, dtype=float)),
    )


@dataclass(frozen=True)
class FootstepPlan:
    """An immutable footstep plan with vectorised time queries.

    Build it with :func:`plan_from_velocity`; see the module docstring for the indexing
    and timing conventions. Modifications (:meth:`with_offsets`, :meth:`adjusted`) return
    a new plan.

    Attributes:
        footsteps: The footprints, initial ones first, in placement order.
        config: The gait parameters (swing height, box size, final double support, ...).
    """

    footsteps: tuple[Footstep, ...]
    config: GaitConfig
    _phases: PhaseTable = field(init=False, repr=False, compare=False)
    _xyz: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _yaw: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _t_start: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _t_land: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _foot_steps: tuple[NDArray[np.int64], NDArray[np.int64]] = field(
        init=False, repr=False, compare=False
    )
    _step_start: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _step_duration: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _support: NDArray[np.bool_] = field(init=False, repr=False, compare=False)
    _redirects: tuple[NDArray, NDArray, NDArray] | None = field(
        init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        """Check alternation and timing, then precompute the lookup tables."""
        steps = tuple(self.footsteps)
        object.__setattr__(self, "footsteps", steps)
        if len(steps) < 3:
            raise ValueError(f"a plan needs at least 3 footsteps, got {len(steps)}")
        for j in range(1, len(steps)):
            if steps[j].foot == steps[j - 1].foot:
                raise ValueError(f"footsteps must alternate feet; {j - 1} and {j} do not")
        if steps[0].t_land != steps[1].t_land:
            raise ValueError("the two initial footprints must share the plan start time")
        for j in range(2, len(steps)):
            if steps[j].t_start != steps[j - 2].t_end_support:
                raise ValueError(
                    f"footsteps[{j}].t_start must equal footsteps[{j - 2}].t_end_support"
                )
        object.__setattr__(
            self, "_phases", _build_phase_table(
                steps, self.config.final_double_support_s, self.config.zmp_box_offset_m
            )
        )
        object.__setattr__(self, "_xyz", _readonly(np.array([s.position for s in steps])))
        object.__setattr__(self, "_yaw", _readonly(np.array([s.yaw for s in steps])))
        object.__setattr__(self, "_t_start", _readonly(np.array([s.t_start for s in steps])))
        object.__setattr__(self, "_t_land", _readonly(np.array([s.t_land for s in steps])))
        redirects = [(j, s.redirect) for j, s in enumerate(steps) if s.redirect is not None]
        if redirects:
            t_r = np.full(len(steps), np.nan)
            offset, rate = np.zeros((len(steps), 4)), np.zeros((len(steps), 4))
            for j, r in redirects:
                t_r[j], offset[j], rate[j] = r.t_s, r.offset, r.rate
            table = (_readonly(t_r), _readonly(offset), _readonly(rate))
        else:
            table = None
        object.__setattr__(self, "_redirects", table)
        foot_steps = tuple(
            _readonly(np.array([j for j, s in enumerate(steps) if s.foot == foot]))
            for foot in FOOT_ORDER
        )
        object.__setattr__(self, "_foot_steps", foot_steps)
        object.__setattr__(self, "_support", _readonly(_support_table(self._phases)))
        # Steps -1 (initial double support) .. S (standing): single-support starts.
        phase_start = self._phases.start_s
        step_start = np.concatenate([phase_start[:1], phase_start[1::2]])
        object.__setattr__(self, "_step_start", _readonly(step_start))
        step_duration = np.append(np.diff(step_start), np.inf)
        object.__setattr__(self, "_step_duration", _readonly(step_duration))

    # ----------------------------------------------------------------------------------
    # Plan-wide quantities
    # ----------------------------------------------------------------------------------
    def __len__(self) -> int:
        """Number of footprints, initial ones included."""
        return len(self.footsteps)

    def __getitem__(self, index: int) -> Footstep:
        """The footprint ``index``."""
        return self.footsteps[index]

    @property
    def num_swings(self) -> int:
        """Number of walking footsteps (swings)."""
        return len(self.footsteps) - 2

    @property
    def start_time(self) -> float:
        """Plan start [s]: beginning of the initial double support."""
        return float(self._phases.start_s[0])

    @property
    def end_time(self) -> float:
        """Plan end [s]: end of the final double support; the state is held afterwards."""
        return float(self._phases.start_s[-1])

    @property
    def phases(self) -> PhaseTable:
        """The per-phase lookup tables (read-only arrays)."""
        return self._phases

    @property
    def phase_start_s(self) -> NDArray[np.float64]:
        """Start time of every phase [s], shape ``(2 · num_swings + 2,)`` (read-only)."""
        return self._phases.start_s

    @property
    def positions(self) -> NDArray[np.float64]:
        """Footprint positions ``(M, 3)`` [m] (read-only)."""
        return self._xyz

    @property
    def yaws(self) -> NDArray[np.float64]:
        """Footprint yaws ``(M,)`` [rad] (read-only)."""
        return self._yaw

    @property
    def t_start(self) -> NDArray[np.float64]:
        """Footprint ``t_start`` (lift-off of the swing towards it), ``(M,)`` [s]."""
        return self._t_start

    @property
    def foot_footprints(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Indices of the footprints of each foot, (left, right), in order (read-only)."""
        return self._foot_steps

    @property
    def t_land(self) -> NDArray[np.float64]:
        """Footprint touch-down times ``(M,)`` [s]."""
        return self._t_land

    # ----------------------------------------------------------------------------------
    # Time queries, vectorised over t
    # ----------------------------------------------------------------------------------
    @property
    def redirects(self) -> tuple[NDArray, NDArray, NDArray] | None:
        """``(t_s (n,), offset (n, 4), rate (n, 4))`` of the footprints' :class:`SwingRedirect`
        (``t_s`` NaN where there is none), or ``None`` when no swing was redirected."""
        return self._redirects

    def phase_index(self, t: ArrayLike) -> NDArray[np.int64]:
        """Index of the support phase at times ``t`` [s] (see the module docstring).

        Args:
            t: Times [s], shape ``(N,)``.

        Returns:
            Phase indices, shape ``(N,)``: 0 for the initial double support (and before
            the start), ``2 s + 1`` / ``2 s + 2`` for the single / double support of swing
            ``s``, ``2 · num_swings + 1`` once the plan has ended.
        """
        t = np.asarray(t, dtype=float)
        index = np.empty(t.shape, dtype=np.int64)
        _phase_index(t.reshape(-1), self._phases.start_s, EVENT_TOLERANCE_S, index.reshape(-1))
        return index if index.ndim else index[()]

    def phase_progress(self, t: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Phase index and the fraction of the phase elapsed, in ``[0, 1]``.

        Args:
            t: Times [s], shape ``(N,)``.

        Returns:
            ``(index, fraction)``, both of shape ``(N,)``; the fraction is 0 before the
            plan start and in the final standing phase.
        """
        t = np.asarray(t, dtype=float)
        index = self.phase_index(t)
        elapsed = t - self._phases.start_s[index]
        # clip to [0, 1] with the bare ufuncs (np.clip's wrapper: this runs every tick)
        fraction = np.minimum(np.maximum(elapsed / self._phases.duration_s[index], 0.0), 1.0)
        return index, fraction

    def is_double_support(self, t: ArrayLike) -> NDArray[np.bool_]:
        """Whether both feet are in contact at times ``t`` [s], shape ``(N,)``."""
        return self._phases.double_support[self.phase_index(t)]

    def contact_flags(self, t: ArrayLike) -> NDArray[np.bool_]:
        """Contact state at times ``t`` [s], shape ``(N, 2)``, columns (left, right)."""
        return self._phases.contact[self.phase_index(t)]

    def support_flags(self, t: ArrayLike) -> NDArray[np.bool_]:
        """The support foot at times ``t`` [s], shape ``(N, 2)``, columns (left, right).

        In single support the stance foot; in double support the stance foot of the single
        support before it (of the one after it for the initial double support); both feet
        while standing after the end. The contact set of the paper's reference
        implementation (``MPCConfig.double_support_contact="support"``).
        """
        return self._support[self.phase_index(t)]

    def swing_target_index(self, t: ArrayLike) -> NDArray[np.int64]:
        """Footprint the swing foot is moving to at times ``t``, -1 in double support."""
        return self._phases.swing_target[self.phase_index(t)]

    def footprint_index(self, foot: Foot, t: ArrayLike) -> NDArray[np.int64]:
        """Footprint that ``foot`` is on, or is swinging to, at times ``t`` [s].

        Args:
            foot: ``"left"`` or ``"right"``.
            t: Times [s], shape ``(N,)``.

        Returns:
            Footprint indices, shape ``(N,)``: the latest footprint of ``foot`` whose swing
            has started (its ``t_start <= t``, to :data:`EVENT_TOLERANCE_S`); the initial
            one before the plan start.
        """
        indices = self._foot_steps[_foot_column(foot)]
        t = np.asarray(t, dtype=float) + EVENT_TOLERANCE_S
        position = np.searchsorted(self._t_start[indices], t, side="right") - 1
        return indices[np.maximum(position, 0)]

    def step_index(self, t: ArrayLike) -> NDArray[np.int64]:
        """Index ``s`` of the step (swing ``s`` plus the double support after it).

        Returns -1 during the initial double support (and before it) and ``num_swings``
        once the plan has ended, shape ``(N,)``.
        """
        index = self.phase_index(t)
        return np.where(index == 0, -1, (index - 1) // 2)

    def gait_phase(self, t: ArrayLike) -> NDArray[np.float64]:
        """Fraction of the current step elapsed, in ``[0, 1)``, at times ``t`` [s].

        A step is the swing of one foot followed by the double support after it; the
        initial double support counts as step -1. Before the start and after the end the
        phase is 0.
        """
        t = np.asarray(t, dtype=float)
        row = self.step_index(t) + 1
        phase = np.clip((t - self._step_start[row]) / self._step_duration[row], 0.0, 1.0)
        return np.where(phase < 1.0, phase, 0.0)

    def upcoming_indices(self, t: float, count: int) -> tuple[int, ...]:
        """Indices of the next ``count`` footprints not yet touched down at time ``t``.

        These are the footprints that :meth:`with_offsets` may still move. Fewer are
        returned near the end of the plan.

        Args:
            t: Current time [s].
            count: How many footprints at most, ``>= 0``.
        """
        if count < 0:
            raise ValueError(f"count must be >= 0, got {count}")
        pending = np.flatnonzero(self._t_land > t)
        return tuple(int(j) for j in pending[:count])

    # ----------------------------------------------------------------------------------
    # Modification (e.g. residuals of a learned policy), returning a new plan
    # ----------------------------------------------------------------------------------
    def adjusted(self, offsets: Mapping[int, tuple[float, float]], *, t: float) -> FootstepPlan:
        """A new plan with some footprints shifted horizontally.

        Offsets add to the current positions. A footprint whose swing is in progress may
        still be moved: its swing reference then retargets (and jumps by the fraction of
        the swing already done times the offset).

        Args:
            offsets: ``{index: (dx, dy)}`` world-frame shifts [m].
            t: Current time [s]: footprints already landed (``t_land <= t``, including the
                initial ones and those in contact) cannot be moved.

        Returns:
            The adjusted plan; the timing is unchanged.

        Raises:
            ValueError: If an index is out of range or its footprint has already landed.
        """
        steps = list(self.footsteps)
        for index, (dx, dy) in offsets.items():
            if not 0 <= index < len(steps):
                raise ValueError(f"footstep index {index} out of range [0, {len(steps) - 1}]")
            step = steps[index]
            if step.t_land <= t:
                raise ValueError(
                    f"footstep {index} landed at t = {step.t_land:.3f} s <= t = {t:.3f} s "
                    "and can no longer be moved"
                )
            x, y, z = step.position
            steps[index] = replace(step, position=(x + float(dx), y + float(dy), z))
        return FootstepPlan(footsteps=tuple(steps), config=self.config)

    def retimed(self, advance_s: float, *, t: float) -> FootstepPlan:
        """A new plan whose swing in progress at ``t`` lands ``advance_s`` earlier.

        Every later event (touch-downs, lift-offs, the plan's end) moves by the same
        amount, so the phases after the touch-down keep their durations. The swing
        reference re-times with it: its progress jumps to ``(t - t_start) / T_s'`` for the
        shortened swing ``T_s' = T_s - advance_s``.

        Args:
            advance_s: how much earlier [s], below ``t_land - t``; a negative value
                delays the touch-down.
            t: Current time [s], inside the single support of a swing.

        Raises:
            ValueError: If no swing is in progress at ``t`` or the touch-down would not be
                after ``t``.
        """
        advance_s = float(advance_s)
        pending = self.upcoming_indices(t, 1)
        if not pending or self.footsteps[pending[0]].t_start > t + EVENT_TOLERANCE_S:
            raise ValueError(f"retimed: no swing in progress at t = {t:.3f} s")
        landing = self.footsteps[pending[0]]
        if not landing.t_land - advance_s > t:
            raise ValueError(
                f"retimed: advance_s = {advance_s:.3f} s must be < {landing.t_land - t:.3f} s, "
                f"the time left to the touch-down at t = {t:.3f} s"
            )

        def shift(event: float) -> float:
            return event - advance_s if event > t else event

        steps = tuple(
            replace(s, t_start=shift(s.t_start), t_land=shift(s.t_land),
                    t_end_support=shift(s.t_end_support))
            for s in self.footsteps
        )  # fmt: skip
        return FootstepPlan(footsteps=steps, config=self.config)

    def with_offsets(self, index: int, dx: float, dy: float, *, t: float) -> FootstepPlan:
        """A new plan with footprint ``index`` shifted by ``(dx, dy)`` [m] (world frame).

        See :meth:`adjusted`; raises ``ValueError`` if the footprint has landed by ``t``.
        """
        return self.adjusted({index: (dx, dy)}, t=t)


def _path_pose(
    config: GaitConfig, origin_xy: NDArray[np.float64], heading0_rad: float, tau_s: float
) -> tuple[NDArray[np.float64], float]:
    """Pose of the path centre after moving for ``tau_s`` seconds at the commanded twist.

    The path integrates the body-frame velocity ``(v, v_lat)`` rotated by the heading
    ``θ(τ) = θ0 + ω τ``. With ``ω ≠ 0`` the integral is the circular arc

        x(τ) = x0 + [v (sin θ - sin θ0) + v_lat (cos θ - cos θ0)] / ω
        y(τ) = y0 + [v (cos θ0 - cos θ) + v_lat (sin θ - sin θ0)] / ω,

    which tends to the straight line ``p0 + τ R(θ0) (v, v_lat)`` as ``ω → 0``.
    """
    v, v_lat, omega = config.velocity_mps, config.lateral_velocity_mps, config.yaw_rate_rps
    heading = heading0_rad + omega * tau_s
    if abs(omega) < 1e-9:
        c, s = math.cos(heading0_rad), math.sin(heading0_rad)
        displacement = tau_s * np.array([c * v - s * v_lat, s * v + c * v_lat])
    else:
        ds = math.sin(heading) - math.sin(heading0_rad)
        dc = math.cos(heading) - math.cos(heading0_rad)
        displacement = np.array([v * ds + v_lat * dc, -v * dc + v_lat * ds]) / omega
    return origin_xy + displacement, heading


def plan_from_velocity(
    config: GaitConfig,
    left_sole_xy_yaw: ArrayLike,
    right_sole_xy_yaw: ArrayLike,
    *,
    t_start_s: float = 0.0,
    sole_height_m: float = 0.0,
) -> FootstepPlan:
    """Plan footsteps around the path of a constant velocity command (Section VII).

    The path starts at the midpoint between the initial soles, heading along their mean
    yaw, and moves at ``(velocity_mps, lateral_velocity_mps)`` in its own frame while
    turning at ``yaw_rate_rps`` (a straight line, or a circular arc). Swing ``s`` places its
    foot at path time ``τ_s = min(s + 1, S - 1) · T`` (``T`` the step duration, ``S`` the
    number of swings), offset by ``±foot_separation_m / 2`` to the left / right of the path
    and aligned with its heading. Consecutive footprints are therefore one step length
    ``L = v · T`` apart along the path, so the average speed is ``v``; the first swing moves
    its foot by ``L`` (half a stride of ``2 L``) and the middle swings by ``2 L``. The two
    stop swings (``S ≥ 3``) place their feet at ``τ = (S − 2 + f) T``, ``f`` the
    ``stop_step_fraction``: the last advancing step is ``f L`` long, and the closing swing
    lands beside the other foot, so the robot starts and ends with its feet side by side.
    With ``f = 0.5`` this is the plan of the paper's reference implementation, whose speed
    command halves over the step before the stop.

    Timing: the initial double support ``[t0, t0 + T_i)`` (the dummy step), then swing
    ``s`` lifts off at ``t0 + T_i + s T``, lands ``single_support_s`` later and is followed
    by ``double_support_s`` of double support, except after the last swing, which is
    followed by the final double support of ``final_double_support_s``.

    Args:
        config: Gait parameters.
        left_sole_xy_yaw: Initial left sole ``(x [m], y [m], yaw [rad])``.
        right_sole_xy_yaw: Initial right sole ``(x [m], y [m], yaw [rad])``.
        t_start_s: Plan start time ``t0`` [s].
        sole_height_m: Height of the sole frames on the ground [m].

    Returns:
        The plan, with ``config.num_steps + 2`` footprints.
    """
    left = np.asarray(left_sole_xy_yaw, dtype=float).reshape(3)
    right = np.asarray(right_sole_xy_yaw, dtype=float).reshape(3)
    initial = {"left": left, "right": right}
    origin_xy = 0.5 * (left[:2] + right[:2])
    heading0 = float(left[2] + 0.5 * wrap_angle(right[2] - left[2]))

    swing_first = other_foot(config.first_support)
    feet: list[Foot] = [swing_first, config.first_support]
    poses: list[tuple[float, float, float]] = [
        (*initial[foot][:2], float(initial[foot][2])) for foot in feet
    ]
    t_starts = [t_start_s, t_start_s]
    t_lands = [t_start_s, t_start_s]

    num_swings, step_s = config.num_steps, config.step_duration_s
    half_width = 0.5 * config.foot_separation_m
    for s in range(num_swings):
        foot = feet[s % 2]
        tau = min(s + 1, num_swings - 1) * step_s
        if num_swings >= 3 and s >= num_swings - 2:
            tau -= (1.0 - config.stop_step_fraction) * step_s
        centre, heading = _path_pose(config, origin_xy, heading0, tau)
        side = 1.0 if foot == "left" else -1.0
        xy = centre + side * half_width * np.array([-math.sin(heading), math.cos(heading)])
        feet.append(foot)
        poses.append((float(xy[0]), float(xy[1]), heading))
        lift_off = t_start_s + config.initial_double_support_s + s * step_s
        t_starts.append(lift_off)
        t_lands.append(lift_off + config.single_support_s)

    count = len(feet)
    t_ends = [t_starts[j + 2] if j + 2 < count else math.inf for j in range(count)]
    footsteps = tuple(
        Footstep(
            position=(x, y, sole_height_m),
            yaw=yaw,
            foot=feet[j],
            t_start=t_starts[j],
            t_land=t_lands[j],
            t_end_support=t_ends[j],
        )
        for j, (x, y, yaw) in enumerate(poses)
    )
    return FootstepPlan(footsteps=footsteps, config=config)
