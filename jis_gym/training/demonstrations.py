"""Demonstrations of the footstep residual from a search: which held action saves a push?

The analytic adaptation (``base="adaptation"``, the task's base planner) falls on some
pushes that a residual held from the push on would save (docs/deviations.md §15, the
probe of ``evaluation/adaptation_failures.py``). A policy trained by reinforcement
learning rarely finds those actions: its exploration changes the action every decision,
and one push per episode teaches little. This module finds them by search, on episodes of
the task's own distribution (its gaits, its random pushes, never the evaluation's grid):

1. walk the episode of ``seed`` with a zero residual (which is the base planner exactly);
2. if it falls, snapshot the env at the first decision a policy could react to the push
   (``react_s`` after its start), and from there try the constant actions of
   :data:`CANDIDATES` in turn, each held for ``hold_s`` and zero after it, until one walks
   the episode to its end;
3. keep the episode's observations and actions: a zero action throughout, or zero, the
   saving action over the hold, zero again.

With a ``policy``, :func:`search_episode` searches where that policy falls instead: the
policy, not the zero residual, walks the episode up to the snapshot and from it, and where
it falls the candidates (the zero action among them, if listed) are tried from its own
state. Its decisions before the snapshot are kept, labelled zero (before a push there is
nothing to adapt: the unpushed gaits walk with a zero residual), and a saving candidate's
run after them as above. This is a second round of the search on the states a first fit
reaches (DAgger's idea, Ross et al. 2011, with the search as the expert at the push).

:func:`collect` runs it over many seeds in worker processes, one ``.npz`` per seed, so that
an interrupted collection resumes where it stopped. :mod:`jis_gym.training.cloning` fits a
policy to the result.
"""

from __future__ import annotations

import concurrent.futures as cf
import copy
import itertools
import json
import math
import multiprocessing as mp
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "CANDIDATES",
    "Demonstration",
    "SearchConfig",
    "collect",
    "load_demonstrations",
    "outcome_counts",
    "search_episode",
]

#: The constant actions tried, in ``{−1, 0, 1}³`` without zero, the smallest first (by the
#: number of non-zero components, then in a fixed order): the first that saves is kept.
CANDIDATES: tuple[tuple[float, float, float], ...] = tuple(
    sorted((a for a in itertools.product((-1.0, 0.0, 1.0), repeat=3) if any(a)),
           key=lambda a: (sum(x != 0 for x in a), a))
)  # fmt: skip

#: Outcomes of a searched episode.
OUTCOMES = ("walked", "saved", "unsaved")


@dataclass(frozen=True, kw_only=True)
class SearchConfig:
    """What the search runs and tries.

    Attributes:
        env_id: the task (its registered gaits, pushes and action settings).
        env_kwargs: arguments beyond the registered ones (as ``jis-train --env-kwargs``).
        react_s: the hold starts at the first decision at least this long after the push
            starts [s], in [0, 1]: a policy sees a push in its observation, not before.
        hold_s: how long a candidate is held [s], in (0, 20]; zero after it, so that the
            demonstration returns to the base planner once the push is absorbed.
        candidates: the actions tried, in order (each in the action box).
        min_fall_s: a zero run that falls sooner than this after the hold starts [s], in
            [0, 5], is not searched (``"unsaved"``, ``tried`` 0): at the default rate
            limits (0.1 m/s, 0.1 s/s) the residual has moved a footprint by at most 4 cm
            by then, and the six such falls of a first, full search were saved by none of
            the 26 candidates (docs/deviations.md §15). 0 searches every fall.
    """

    env_id: str = "jis_gym/HRP4PushRecovery-v3"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    react_s: float = 0.05
    hold_s: float = 1.0
    candidates: tuple[tuple[float, ...], ...] = CANDIDATES
    min_fall_s: float = 0.4

    def __post_init__(self) -> None:
        if not (isinstance(self.min_fall_s, (int, float)) and 0.0 <= self.min_fall_s <= 5.0):
            raise ValueError(f"min_fall_s must be in [0, 5] s, got {self.min_fall_s!r}")
        if not (isinstance(self.react_s, (int, float)) and 0.0 <= self.react_s <= 1.0):
            raise ValueError(f"react_s must be in [0, 1] s, got {self.react_s!r}")
        if not (isinstance(self.hold_s, (int, float)) and 0.0 < self.hold_s <= 20.0):
            raise ValueError(f"hold_s must be in (0, 20] s, got {self.hold_s!r}")
        candidates = tuple(tuple(float(x) for x in a) for a in self.candidates)
        if not candidates or not all(
            all(math.isfinite(x) and -1.0 <= x <= 1.0 for x in a) for a in candidates
        ):
            raise ValueError("candidates must be a non-empty sequence of actions in [-1, 1]")
        object.__setattr__(self, "candidates", candidates)


@dataclass(frozen=True)
class Demonstration:
    """One searched episode.

    Attributes:
        seed: the episode's ``reset`` seed.
        outcome: ``"walked"`` (the zero residual walks), ``"saved"`` (a candidate held over
            ``hold_window_s`` walks) or ``"unsaved"`` (it falls, and no candidate walks).
        observations: ``(T, n)`` the observation before each decision.
        actions: ``(T, m)`` the action taken (of the zero run when unsaved), the label:
            with a search ``policy``, its decisions before the hold are labelled zero, and
            those after the hold are kept only when saved.
        times_s: ``(T,)`` the simulated time of each observation.
        action: the saving action (zeros unless saved).
        hold_window_s: ``(start, end)`` of the hold [s] (NaN without a push).
        tried: how many candidates were run.
        pushes: the episode's pushes (``Push`` fields).
    """

    seed: int
    outcome: str
    observations: np.ndarray
    actions: np.ndarray
    times_s: np.ndarray
    action: np.ndarray
    hold_window_s: tuple[float, float]
    tried: int
    pushes: list[dict[str, float]]

    def save(self, path: Path) -> None:
        """``path`` (``.npz``, no pickled objects), written atomically."""
        tmp = path.with_suffix(".tmp.npz")
        np.savez(
            tmp, seed=self.seed, outcome=self.outcome, observations=self.observations,
            actions=self.actions, times_s=self.times_s, action=self.action,
            hold_window_s=np.array(self.hold_window_s), tried=self.tried,
            pushes=json.dumps(self.pushes),
        )  # fmt: skip
        tmp.replace(path)

    @classmethod
    def load(cls, path: Path) -> Demonstration:
        with np.load(path, allow_pickle=False) as z:
            return cls(
                seed=int(z["seed"]), outcome=str(z["outcome"]), observations=z["observations"],
                actions=z["actions"], times_s=z["times_s"], action=z["action"],
                hold_window_s=tuple(float(x) for x in z["hold_window_s"]),
                tried=int(z["tried"]), pushes=json.loads(str(z["pushes"])),
            )  # fmt: skip


def _snapshot(env):
    """An independent copy of an ``HRP4WalkEnv`` in mid-episode (its simulator, controller
    and plan; the QP solver starts cold, which gives the same solutions). ``copy.deepcopy``
    of the env itself would rebuild it from its constructor arguments (``EzPickle``)."""
    clone = object.__new__(type(env))
    clone.__dict__.update(copy.deepcopy(env.__dict__))
    return clone


def _walk(env, obs: np.ndarray, t: float, steps: int, policy, until_s: float = math.inf):
    """Step ``env`` (whose last observation ``obs`` was taken at ``t``) with
    ``policy(observation, time_s)`` until it ends, ``steps`` decisions pass or an
    observation is taken at ``until_s`` or later; (fell, ended, observations, actions,
    times, the last observation, its time), each observation the one its action saw."""
    observations, actions, times = [], [], []
    for _ in range(steps):
        if t >= until_s - 1e-9:
            break
        action = policy(obs, t)
        observations.append(obs)
        actions.append(action)
        times.append(t)
        obs, _, terminated, truncated, info = env.step(action)
        t = float(info["time_s"])
        if terminated or truncated:
            return terminated, True, observations, actions, times, obs, t
    return False, False, observations, actions, times, obs, t


def _max_steps(config: SearchConfig) -> int:
    """The episode's decision limit, as ``gym.make`` sets it (its ``max_episode_steps``
    argument, else the registered one); the search steps the unwrapped env."""
    import gymnasium as gym

    limit = config.env_kwargs.get("max_episode_steps", gym.spec(config.env_id).max_episode_steps)
    return int(limit) if limit is not None else 10**6


def search_episode(seed: int, config: SearchConfig, env=None, policy=None) -> Demonstration:
    """Search the episode of ``seed`` (see the module docstring). ``env``: an unwrapped
    env of ``config`` to reuse (made and closed here if None). ``policy``: the base run's
    actor, ``policy(observation) -> action`` (None: the zero residual)."""
    import gymnasium as gym

    import jis_gym  # noqa: F401  (registers the envs)

    own = env is None
    if own:
        env = gym.make(config.env_id, **config.env_kwargs).unwrapped
    max_steps = _max_steps(config)
    try:
        obs, info = env.reset(seed=seed)
        t, pushes = float(info["time_s"]), info["pushes"]
        zero = np.zeros(env.action_space.shape)

        def base(o: np.ndarray, _t: float) -> np.ndarray:
            return zero if policy is None else np.asarray(policy(o), float).reshape(zero.shape)

        no_window = (math.nan, math.nan)
        if not pushes:
            fell, _, o, a, ts, *_ = _walk(env, obs, t, max_steps, base)
            return _demo(seed, "unsaved" if fell else "walked", o, _labels(a, policy), ts, zero,
                         no_window, 0, pushes)  # fmt: skip
        # The base run up to the first decision at or after the reaction time.
        react = pushes[0]["start_s"] + config.react_s
        fell, ended, o, a, ts, obs, t = _walk(env, obs, t, max_steps, base, react)
        prefix = (o, _labels(a, policy), ts)
        if ended:  # before a policy could react
            return _demo(seed, "unsaved" if fell else "walked", *prefix, zero, no_window, 0,
                         pushes)  # fmt: skip
        left = max_steps - len(prefix[0])
        snapshot = (_snapshot(env), obs, t)
        window = (t, t + config.hold_s)
        fell, _, o, a, ts, *_ = _walk(env, obs, t, left, base)
        # What is kept of the base run: all of the zero run; the policy's prefix only.
        base_run = prefix if policy is not None else tuple(
            p + n for p, n in zip(prefix, (o, a, ts), strict=True))  # fmt: skip
        if not fell:
            return _demo(seed, "walked", *base_run, zero, window, 0, pushes)
        fall_s = ts[-1] + env.dt if ts else t
        if fall_s < window[0] + config.min_fall_s - 1e-9:  # too fast to act on
            return _demo(seed, "unsaved", *base_run, zero, window, 0, pushes)
        for k, candidate in enumerate(config.candidates, start=1):
            held = np.asarray(candidate, dtype=np.float64).reshape(zero.shape)
            trial = _snapshot(snapshot[0])

            def hold(_obs, time_s: float, held=held) -> np.ndarray:
                return held if time_s < window[1] - 1e-9 else zero

            fell, _, o, a, ts, *_ = _walk(trial, snapshot[1], snapshot[2], left, hold)
            trial.close()
            if not fell:
                run = tuple(p + n for p, n in zip(prefix, (o, a, ts), strict=True))
                return _demo(seed, "saved", *run, held, window, k, pushes)
        return _demo(seed, "unsaved", *base_run, zero, window, len(config.candidates), pushes)
    finally:
        if own:
            env.close()


def _labels(actions: list[np.ndarray], policy) -> list[np.ndarray]:
    """The labels of a base run's decisions: its actions (zero) for the zero residual,
    zero for a policy's (module docstring)."""
    return actions if policy is None else [np.zeros_like(a) for a in actions]


def _demo(seed, outcome, o, a, t, action, window, tried, pushes) -> Demonstration:
    return Demonstration(
        seed=int(seed), outcome=outcome, observations=np.asarray(o, dtype=np.float64),
        actions=np.asarray(a, dtype=np.float64), times_s=np.asarray(t, dtype=np.float64),
        action=np.asarray(action, dtype=np.float64).ravel(),
        hold_window_s=(float(window[0]), float(window[1])), tried=int(tried), pushes=pushes,
    )  # fmt: skip


_WORKER_ENV: dict[str, Any] = {}


def _search_job(job: tuple[int, dict[str, Any], str, str | None]) -> tuple[int, str]:
    """Worker: search one seed with a per-process env (and policy), save it; (seed,
    outcome)."""
    import gymnasium as gym

    import jis_gym  # noqa: F401
    from jis_gym.training.policy import Policy

    seed, config_dict, path, policy_path = job
    config = SearchConfig(**config_dict)
    key = json.dumps([config_dict, policy_path], sort_keys=True, default=str)
    if _WORKER_ENV.get("key") != key:
        if "env" in _WORKER_ENV:
            _WORKER_ENV["env"].close()
        _WORKER_ENV.update(key=key, env=gym.make(config.env_id, **config.env_kwargs).unwrapped,
                           policy=None if policy_path is None else Policy.load(policy_path))
    demo = search_episode(seed, config, _WORKER_ENV["env"], _WORKER_ENV["policy"])
    demo.save(Path(path))
    return seed, demo.outcome


def demonstration_path(folder: Path, seed: int) -> Path:
    return Path(folder) / f"seed-{seed:06d}.npz"


def collect(
    folder: str | Path, seeds: Iterable[int], config: SearchConfig, *, workers: int = 1,
    progress: bool = True, policy: str | Path | None = None,
) -> list[Demonstration]:
    """Search every seed not yet in ``folder`` (resumable), in ``workers`` processes;
    the demonstrations of all of ``seeds``. ``policy``: the prefix of a saved policy whose
    failures are searched (:func:`search_episode`). ``folder/search.json`` records the
    config (and the policy's digest); a folder searched with another is refused."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    config_dict = asdict(config)
    record = folder / "search.json"
    stored = json.loads(json.dumps(config_dict))
    if policy is not None:
        from jis_gym.training.policy import policy_digest

        stored["policy_digest"] = policy_digest(policy)
    if record.is_file() and json.loads(record.read_text()) != stored:
        raise ValueError(f"{folder} holds demonstrations of another search config "
                         f"({record}); use another folder")  # fmt: skip
    record.write_text(json.dumps(stored, indent=1))
    seeds = list(seeds)
    todo = [s for s in seeds if not demonstration_path(folder, s).is_file()]
    policy_path = None if policy is None else str(policy)
    jobs = [(s, config_dict, str(demonstration_path(folder, s)), policy_path) for s in todo]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(seeds), initial=len(seeds) - len(todo), desc="demonstrations")
    ctx = mp.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        for _seed, _outcome in pool.map(_search_job, jobs):
            if bar is not None:
                bar.update(1)
    if bar is not None:
        bar.close()
    return load_demonstrations(folder, seeds)


def outcome_counts(demos: Iterable[Demonstration]) -> dict[str, int]:
    """How many of ``demos`` had each outcome (:data:`OUTCOMES`)."""
    counts = dict.fromkeys(OUTCOMES, 0)
    for d in demos:
        counts[d.outcome] += 1
    return counts


def load_demonstrations(
    folder: str | Path, seeds: Sequence[int] | None = None
) -> list[Demonstration]:
    """The demonstrations in ``folder`` (of ``seeds``, or all), by seed."""
    folder = Path(folder)
    if seeds is None:
        paths = sorted(folder.glob("seed-*.npz"))
    else:
        paths = [demonstration_path(folder, s) for s in seeds]
    return [Demonstration.load(p) for p in paths if p.is_file() and ".tmp" not in p.name]


def main(argv: list[str] | None = None) -> int:
    """``python -m jis_gym.training.demonstrations --out DIR --episodes N [--workers W]``."""
    import argparse
    import sys

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="folder (resumable)")
    parser.add_argument("--env", default=SearchConfig.env_id)
    parser.add_argument("--episodes", type=int, default=100, help="seeds first-seed ... + N-1")
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--hold-s", type=float, default=SearchConfig.hold_s)
    parser.add_argument("--react-s", type=float, default=SearchConfig.react_s)
    parser.add_argument("--min-fall-s", type=float, default=SearchConfig.min_fall_s)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    try:
        if args.episodes < 1 or args.first_seed < 0:
            raise ValueError("--episodes must be >= 1 and --first-seed >= 0")
        config = SearchConfig(env_id=args.env, hold_s=args.hold_s, react_s=args.react_s,
                              min_fall_s=args.min_fall_s)
        seeds = range(args.first_seed, args.first_seed + args.episodes)
        counts = outcome_counts(collect(args.out, seeds, config, workers=args.workers,
                                        progress=not args.no_progress))  # fmt: skip
    except ValueError as exc:
        print(f"demonstrations: {exc}", file=sys.stderr)
        return 2
    print(f"demonstrations in {args.out}: {counts}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
