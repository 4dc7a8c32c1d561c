"""The analytic adaptation's first failures: visible in ``F``, and can a residual save them?

The footstep residual is guided by the feasibility region ``F`` (eq. 18). For each
direction of a recorded push campaign, this script re-runs ``jis-adapt``'s first failing
push through ``HRP4Walk`` with a zero residual on the adaptation (which reproduces
``jis-adapt`` exactly, docs/deviations.md §15) and reports

* the largest normalised offset ``‖(f − f̃) / half width‖_∞`` after the push, when ``f``
  first left ``F`` and in which phase (single or double support): is the fall visible in
  ``F`` at all?
* with ``--probe``, which of the 27 constant actions ``a ∈ {−1, 0, 1}³``, held from the
  push on (zero before), walk the plan to its end: does the action have the authority?

As the baseline it also walks the unpushed gaits and reports the largest offset they reach.

    python evaluation/adaptation_failures.py --out DIR [--probe] [--directions 0 30 ...]
        [--campaign docs/push-campaign-four-controllers]

The pushes are re-run at the start and duration the campaign's runs recorded (an off-grid
campaign such as ``docs/push-offgrid/t2.5-d0.1`` is probed at 2.5 s).

Writes ``DIR/adaptation_failures.json`` and prints one line per run.
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import jis_gym  # noqa: F401  (registers the envs)
from jis_gym.evaluation.campaign import load_results, summarize_push_campaign
from jis_gym.sim.simulator import Push

CAMPAIGN = Path(__file__).resolve().parents[1] / "docs/push-campaign-four-controllers"
UNPUSHED_GAITS = ("standard", "long-step", "short-step", "push-recovery")


def push_timing(campaign: Path, controller: str = "jis-adapt") -> tuple[float, float]:
    """``(start [s], duration [s])`` of the pushes ``controller``'s runs in the campaign
    folder recorded; a campaign whose runs push at several timings is refused."""
    timings = {
        (float(p["start_s"]), float(p["duration_s"]))
        for row in load_results(campaign)
        if row["config"].get("controller") == controller and (p := row["config"].get("push"))
    }
    if len(timings) != 1:
        raise SystemExit(f"{campaign}: {controller}'s runs push at {sorted(timings) or 'no'} "
                         "timings; one (start, duration) is needed")  # fmt: skip
    return timings.pop()


def first_failures(campaign: Path, controller: str = "jis-adapt") -> dict[float, float]:
    """Per direction [deg], the smallest force [N] at which ``controller`` fell in the
    campaign folder's ``results.jsonl`` (read as ``jis-eval push-campaign`` reads it)."""
    grid = summarize_push_campaign(load_results(campaign))["success_grid"].get(controller, {})
    return {
        float(d): min(float(f) for f, ok in forces.items() if not ok)
        for d, forces in sorted(grid.items(), key=lambda item: float(item[0]))
        if not all(forces.values())
    }


def push_env(push: Push) -> gym.Env:
    """The campaign's run of ``push`` (8-step push-recovery gait, 1 s standing after it)."""
    return gym.make("jis_gym/HRP4Walk-v1", gait="push-recovery", settle_s=1.0,
                    gait_overrides={"num_steps": 8}, pushes=[push], max_episode_steps=1000)


def walk(
    env: gym.Env, push_start_s: float | None = None, action: np.ndarray | None = None
) -> dict:
    """Run ``env`` to its end with a zero residual, or ``action`` held from
    ``push_start_s`` on; ``f``'s offsets after ``push_start_s``."""
    env.reset(seed=0)
    plan_of = env.unwrapped
    zero = np.zeros(env.action_space.shape)
    times, offsets, single = [], [], []
    t = 0.0
    while True:
        held = action is not None and push_start_s is not None and t >= push_start_s - 1e-9
        *_, terminated, truncated, info = env.step(action if held else zero)
        t, plan = info["time_s"], plan_of.plan
        times.append(t)
        offsets.append(float(np.max(np.abs(info["f_offset"]))))
        single.append(bool(np.any((plan.t_start <= t) & (t < plan.t_land))))
        if terminated or truncated:
            break
    times_a, offsets_a = np.array(times), np.array(offsets)
    after = times_a >= (push_start_s if push_start_s is not None else -np.inf)
    outside = np.flatnonzero(after & (offsets_a > 1.0))
    first = int(outside[0]) if outside.size else None
    return {
        "fell": bool(terminated),
        "end_s": float(times_a[-1]),
        "termination": info["termination_reason"],
        "max_offset": float(offsets_a[after].max()),
        "p99_offset": float(np.percentile(offsets_a[after], 99)),
        "first_outside_s": None if first is None else float(times_a[first]),
        "first_outside_phase": None if first is None else ("single" if single[first] else "double"),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--campaign", type=Path, default=CAMPAIGN,
                        help="a push campaign's folder (its results.jsonl) holding "
                             "jis-adapt's runs")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--probe", action="store_true",
                        help="also try the 27 constant actions on each first failure")
    parser.add_argument("--directions", type=float, nargs="+", default=None,
                        help="only these directions [deg] (default: every failing one)")
    parser.add_argument("--no-unpushed", action="store_true", help="skip the unpushed gaits")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    unpushed = {}
    for gait in () if args.no_unpushed else UNPUSHED_GAITS:
        env = gym.make("jis_gym/HRP4Walk-v1", gait=gait, settle_s=1.0, max_episode_steps=2000)
        unpushed[gait] = walk(env)
        env.close()
        r = unpushed[gait]
        print(f"unpushed {gait:13s} {'fell' if r['fell'] else 'walked'}: max |n| "
              f"{r['max_offset']:.2f}, p99 {r['p99_offset']:.2f}", flush=True)

    failures = {}
    start_s, duration_s = push_timing(args.campaign)
    for direction, force in first_failures(args.campaign).items():
        if args.directions is not None and direction not in args.directions:
            continue
        push = Push(angle_deg=direction, magnitude_n=force, start_s=start_s,
                    duration_s=duration_s)  # fmt: skip
        env = push_env(push)
        r = walk(env, push.start_s) | {"direction_deg": direction, "force_n": force}
        if args.probe:
            r["saving_actions"] = [
                list(a) for a in itertools.product((-1.0, 0.0, 1.0), repeat=3)
                if not walk(env, push.start_s, np.array(a))["fell"]
            ]
        env.close()
        failures[f"{direction:g}"] = r
        where = ("f stayed in F" if r["first_outside_s"] is None else
                 f"f left F at {r['first_outside_s']:.2f} s ({r['first_outside_phase']} support)")
        probe = (f"; {len(r['saving_actions'])} of 27 constant actions walk"
                 if args.probe else "")
        print(f"{direction:5.0f} deg {force:5.0f} N: {'fell' if r['fell'] else 'walked'} at "
              f"{r['end_s']:.2f} s ({r['termination']}); max |n| {r['max_offset']:.2f}; "
              f"{where}{probe}", flush=True)  # fmt: skip

    out = args.out / "adaptation_failures.json"
    out.write_text(json.dumps({"campaign": str(args.campaign), "unpushed": unpushed,
                               "first_failures": failures}, indent=1))  # fmt: skip
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
