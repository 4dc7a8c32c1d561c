"""Learnability: can uniform random actions over the whole action box walk a gait to its end?

Exploration is what a policy starts from: if random actions end every episode in a fall,
nothing can be learned. This runs ``jis_gym/HRP4Walk-v1`` in ``mode="residual"`` with
actions drawn uniformly from the action box (a new one at every decision), no push, for a
number of seeds, with the feasibility filter on and off, and prints how many episodes
walked the plan to its end and how the others ended.

    python benchmarks/bench_learnability.py --seeds 10
    python benchmarks/bench_learnability.py --seeds 10 --gait long-step --base nominal

Each episode is independent (the action generator is seeded with the episode's seed), so
``--workers`` runs them in parallel processes without changing the result.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe  # noqa: E402


def run_episode(seed: int, env_kwargs: dict) -> dict:
    """One episode of uniform random actions; its end and length."""
    import gymnasium as gym

    import jis_gym  # noqa: F401  (registers the env)

    env = gym.make("jis_gym/HRP4Walk-v1", **env_kwargs)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(rng.uniform(low, high))
        steps += 1
        if terminated or truncated:
            break
    residual = env.unwrapped.residual
    env.close()
    return {
        "seed": seed,
        "walked": bool(truncated and info["truncation_reason"] == "plan_end"),
        "end": info["termination_reason"] or info["truncation_reason"],
        "time_s": round(float(info["time_s"]), 2),
        "steps": steps,
        "filtered_ticks": residual.filtered_ticks,
        "outside_ticks": residual.outside_ticks,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=10, help="episodes (seeds 0..N-1)")
    parser.add_argument("--gait", default="standard", help="gait preset (default: standard)")
    parser.add_argument("--base", choices=("nominal", "adaptation"), default="adaptation")
    parser.add_argument(
        "--decision-period", default="0.1", help="seconds per decision, or 'footstep' (default 0.1)"
    )
    parser.add_argument("--filter", choices=("on", "off", "both"), default="both")
    parser.add_argument(
        "--action",
        default="{}",
        help="further ActionConfig fields as JSON, e.g. '{\"max_shift_m\": 0.05}'",
    )
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", type=Path, help="also write the episodes here")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error(f"--seeds must be >= 1, got {args.seeds}")
    period = args.decision_period
    period = period if period == "footstep" else float(period)
    print(describe())
    report = {}
    for filt in ("on", "off") if args.filter == "both" else (args.filter,):
        action = {"base": args.base, "feasibility_filter": filt == "on", **json.loads(args.action)}
        kwargs = {"mode": "residual", "gait": args.gait, "decision_period": period,
                  "action": action}  # fmt: skip
        t0 = time.perf_counter()
        with cf.ProcessPoolExecutor(max_workers=args.workers) as pool:
            rows = list(pool.map(run_episode, range(args.seeds), [kwargs] * args.seeds))
        wall = time.perf_counter() - t0
        walked = sum(r["walked"] for r in rows)
        ends = Counter(r["end"] for r in rows if not r["walked"])
        print(f"filter {filt}: {walked}/{len(rows)} walked the {args.gait} gait to its end "
              f"({dict(ends) or 'no falls'}), {wall:.0f} s wall")  # fmt: skip
        for r in rows:
            print(
                f"  seed {r['seed']:2d}: {r['end']:<10} at {r['time_s']:6.2f} s, "
                f"filtered {r['filtered_ticks']} ticks, outside {r['outside_ticks']}"
            )
        report[filt] = {"walked": walked, "episodes": rows, "env_kwargs": kwargs}
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
