"""How far a footstep-residual policy moves the plan after a push, against the adaptation.

The residual's applied shift and advance follow the policy's request at the rate limits of
``ActionConfig`` (0.1 m/s, 0.1 s/s by default), while the analytic adaptation below it
(``base="adaptation"``) moves a footprint at once. This script runs a policy on the unpushed
standard gait and on the push-recovery gait pushed once, and prints:

* how the policy drives the residual: the fraction of decisions whose action component is
  saturated (``|a| > 0.9``) and the fraction at which it changes sign;
* the range of the applied residual in the ``--window`` seconds after the push, and the
  analytic adaptations of that episode (time, world-frame shift, advance).

    python evaluation/residual_authority.py [--policy PATH] [--angle 90] [--force 70]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import jis_gym  # noqa: F401  (registers the envs)
from jis_gym.sim.simulator import Push
from jis_gym.training import Policy


def run(policy: Policy, gait: str, push: Push | None) -> dict:
    """One episode of ``policy`` on ``gait``; actions, applied residuals and adaptations."""
    kwargs = {k: v for k, v in policy.env_kwargs.items() if k not in ("pushes", "plan_steps")}
    env = gym.make(policy.env_id, **(kwargs | {"gait": gait, "pushes": [push] if push else None}))
    obs, _ = env.reset(seed=0)
    env_u = env.unwrapped
    actions, applied, times = [], [], []
    while True:
        action = policy(obs)
        obs, _, terminated, truncated, info = env.step(action)
        actions.append(action)
        applied.append(env_u.residual.applied.vector()[:3].copy())
        times.append(info["time_s"])
        if terminated or truncated:
            break
    env.close()
    return {
        "actions": np.array(actions), "applied": np.array(applied), "times": np.array(times),
        "adaptations": list(env_u.residual.adaptations), "end": info["termination_reason"],
        "action_config": env_u.action_config,
    }  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", default=None, help="policy prefix (default: the shipped one)")
    parser.add_argument("--angle", type=float, default=90.0, help="push direction [deg]")
    parser.add_argument("--force", type=float, default=70.0, help="push force [N]")
    parser.add_argument("--start", type=float, default=3.0, help="push start [s]")
    parser.add_argument("--window", type=float, default=0.5, help="time after the push [s]")
    args = parser.parse_args(argv)
    if not (args.force >= 0 and args.start >= 0 and args.window > 0):
        parser.error("--force and --start must be >= 0 and --window > 0")
    policy = Policy.load(args.policy)
    push = Push(angle_deg=args.angle, magnitude_n=args.force, start_s=args.start,
                duration_s=0.1)  # fmt: skip
    for gait, p in (("standard", None), ("push-recovery", push)):
        r = run(policy, gait, p)
        if p is None:
            cfg = r["action_config"]
            print(f"rate limits: {cfg.max_shift_rate_mps} m/s, {cfg.max_retiming_rate} s/s")
        a = r["actions"]
        saturated = np.round((np.abs(a) > 0.9).mean(axis=0), 2)
        flips = np.round((np.diff(np.sign(a), axis=0) != 0).mean(axis=0), 2)
        print(f"{gait}{' pushed' if p else ''}: {len(a)} decisions, end {r['end'] or 'walked'};"
              f" |a| > 0.9 at {saturated}, sign changes at {flips} of the decisions")  # fmt: skip
        if p is None:
            continue
        w = (r["times"] > args.start) & (r["times"] <= args.start + args.window)
        span = np.ptp(r["applied"][w], axis=0)
        print(f"  applied residual within {args.window} s of the push: shift range "
              f"{span[0]:.3f} m (x), {span[1]:.3f} m (y), advance range {span[2]:.3f} s")
        for ad in r["adaptations"]:
            if args.start <= ad.time_s <= args.start + args.window:
                dx, dy = ad.shift_m
                print(f"  analytic adaptation at {ad.time_s:.2f} s: shift ({dx:+.3f}, "
                      f"{dy:+.3f}) m, advance {ad.advance_s:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
