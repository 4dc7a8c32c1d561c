"""Held-out survival: how many episodes of the training task a policy walks, paired with the
zero residual on the same episodes.

    python evaluation/policy_survival.py --seeds 100000 100250 --out runs/survival
    python evaluation/policy_survival.py --policy runs/bc/policy_final --seeds 100000 100250 \\
        --out runs/survival
    python evaluation/policy_survival.py --env-kwargs gait:push-recovery \\
        "pushes:{magnitude_n: [40, 120], window_s: [2, 5], duration_s: [0.1, 0.1]}" --out DIR

The push campaigns test a few instants and directions on a force grid, where a residual's
small change of a borderline run moves a direction's maximum by 20 N either way. This asks
the question a residual must answer first on the task's own distribution (its gaits, its
random pushes at random times, on seeds the training never used): does it walk more
episodes than its base? Each seed is walked to its end once with the zero residual (the
base planner and the filter: ``jis-adapt`` on the adaptation base) and once with each
``--policy`` (the shipped one by default). One JSON line per (controller, seed) goes to
``OUT/episodes.jsonl`` as it ends, so a killed run resumes where it stopped; the summary
(walked, and the paired table: walked by both, by the base only, by the policy only)
prints at the end and goes to ``OUT/summary.json``.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import multiprocessing as mp
from pathlib import Path
from typing import Any

import numpy as np

ZERO = "zero"
_WORKER: dict[str, Any] = {}


def _controller(name: str):
    """``name`` as an actor: the zero residual, the shipped policy or a policy prefix."""
    from jis_gym.training.policy import Policy

    if name == ZERO:
        return None
    return Policy.load(None if name == "shipped" else name)


def walk_episode(env_id: str, env_kwargs: dict[str, Any], seed: int, name: str) -> dict[str, Any]:
    """Walk the episode of ``seed`` with the controller ``name`` to its end (worker)."""
    import gymnasium as gym

    import jis_gym  # noqa: F401  (registers the envs)

    key = json.dumps([env_id, env_kwargs, name], sort_keys=True)
    if _WORKER.get("key") != key:
        if "env" in _WORKER:
            _WORKER["env"].close()
        _WORKER.update(key=key, env=gym.make(env_id, **env_kwargs).unwrapped,
                       actor=_controller(name))  # fmt: skip
    env, actor = _WORKER["env"], _WORKER["actor"]
    obs, info = env.reset(seed=seed)
    zero = np.zeros(env.action_space.shape)
    pushes, gait, steps = info["pushes"], info["gait_index"], 0
    while True:
        action = zero if actor is None else np.asarray(actor(obs), float).reshape(zero.shape)
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        if terminated or truncated:
            break
    return {
        "controller": name, "seed": int(seed), "walked": not terminated,
        "time_s": float(info["time_s"]), "decisions": steps,
        "fall": info["termination_reason"] if terminated else None,
        "gait_index": gait, "pushes": pushes,
    }  # fmt: skip


def _job(job: tuple[str, dict[str, Any], int, str]) -> dict[str, Any]:
    return walk_episode(*job)


def summarize(records: list[dict[str, Any]], names: list[str]) -> dict[str, Any]:
    """Walked per controller, and each policy paired with the zero residual by seed."""
    walked = {n: {r["seed"]: r["walked"] for r in records if r["controller"] == n} for n in names}
    seeds = sorted(set.intersection(*(set(w) for w in walked.values())))
    out: dict[str, Any] = {"episodes": len(seeds), "walked": {}, "paired": {}}
    for n in names:
        out["walked"][n] = sum(walked[n][s] for s in seeds)
    for n in names:
        if n == ZERO:
            continue
        base, pol = walked[ZERO], walked[n]
        out["paired"][n] = {
            "both": sum(base[s] and pol[s] for s in seeds),
            "base_only": sum(base[s] and not pol[s] for s in seeds),
            "policy_only": sum(pol[s] and not base[s] for s in seeds),
            "neither": sum(not base[s] and not pol[s] for s in seeds),
        }
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="jis_gym/HRP4PushRecovery-v3", help="the task")
    parser.add_argument("--env-kwargs", nargs="*", default=None, metavar="KEY:VALUE",
                        help="env arguments beyond the registered ones (jis-train)")  # fmt: skip
    parser.add_argument("--policy", nargs="+", default=["shipped"],
                        help="policy prefixes ('shipped': the shipped one)")  # fmt: skip
    parser.add_argument("--seeds", nargs=2, type=int, default=(100000, 100250),
                        metavar=("FIRST", "END"),
                        help="seeds FIRST..END-1 (default: never trained on)")  # fmt: skip
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    first, end = args.seeds
    if not 0 <= first < end:
        parser.error(f"--seeds: need 0 <= FIRST < END, got {first} {end}")
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    from jis_gym.training.train import parse_env_kwargs

    try:
        env_kwargs = parse_env_kwargs(args.env_kwargs)
    except ValueError as exc:
        parser.error(str(exc))
    names = [ZERO, *[str(p) for p in args.policy]]
    for name in names[1:]:  # a missing or malformed policy fails here, not in a worker
        try:
            _controller(name)
        except (FileNotFoundError, ValueError) as exc:
            parser.error(f"--policy {name}: {exc}")

    args.out.mkdir(parents=True, exist_ok=True)
    task = {"env": args.env, "env_kwargs": env_kwargs}
    record = args.out / "task.json"
    if record.is_file() and json.loads(record.read_text()) != json.loads(json.dumps(task)):
        parser.error(f"{args.out} holds episodes of another task ({record}); use another --out")
    record.write_text(json.dumps(task, indent=1))
    log = args.out / "episodes.jsonl"
    records = [json.loads(line) for line in log.read_text().splitlines()] if log.is_file() else []
    done = {(r["controller"], r["seed"]) for r in records}
    jobs = [(args.env, env_kwargs, s, n)
            for n in names for s in range(first, end) if (n, s) not in done]  # fmt: skip
    bar = None
    if not args.no_progress:
        from tqdm.auto import tqdm

        total = len(names) * (end - first)
        bar = tqdm(total=total, initial=total - len(jobs), desc="episodes")
    with (
        cf.ProcessPoolExecutor(args.workers, mp_context=mp.get_context("spawn")) as pool,
        log.open("a") as fh,
    ):
        for record in pool.map(_job, jobs, chunksize=4):
            fh.write(json.dumps(record) + "\n")
            fh.flush()
            records.append(record)
            if bar is not None:
                bar.update(1)
    if bar is not None:
        bar.close()
    wanted = set(range(first, end))
    summary = summarize([r for r in records if r["seed"] in wanted], names)
    summary |= {**task, "seeds": [first, end]}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
