"""The learning curve of a jis-train run, as a PNG, from its TensorBoard log.

    python evaluation/learning_curve.py runs/ppo-s0 --out docs/learning_curve.png

Top: the mean episode return of the training rollouts (stochastic policy, random pushes)
and of the evaluation callback (deterministic policy, the fixed episodes of
``jis_gym.training.train.eval_episodes``), with the zero-residual baseline on the same
episodes (the base planner and the filter alone) when ``--baseline`` is given or computed
(``--compute-baseline``). Bottom: the mean episode length in decisions (a whole plan, no
fall: 100 decisions on v1, 167 on v2's 16.7-s plans and 108 on its short step).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def read_scalars(run: Path) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], float]:
    """``tag -> (steps, values)`` of every scalar in ``run/tb`` (all sub-runs, by step), and
    the wall time the log spans [s] (the calls of a resumed run, first to last event)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    out: dict[str, list[tuple[int, float]]] = {}
    times: list[float] = []
    for folder in sorted((run / "tb").glob("*")):
        acc = EventAccumulator(str(folder))
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            events = acc.Scalars(tag)
            out.setdefault(tag, []).extend((e.step, e.value) for e in events)
            times += [e.wall_time for e in events]
    result = {}
    for tag, pairs in out.items():
        pairs = sorted(dict(pairs).items())  # a resumed run may log a step twice
        result[tag] = (np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs]))
    return result, (max(times) - min(times) if times else 0.0)


def zero_residual_baseline(env_id: str) -> tuple[float, float]:
    """Mean return and length of the zero action on the evaluation callback's episodes
    (:func:`jis_gym.training.train.eval_episodes`)."""
    import gymnasium as gym

    import jis_gym  # noqa: F401
    from jis_gym.training.train import eval_episodes

    returns, lengths = [], []
    for kwargs in eval_episodes(env_id):
        env = gym.make(env_id, **kwargs)
        env.reset(seed=0)
        total, n = 0.0, 0
        while True:
            _, r, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
            total, n = total + r, n + 1
            if terminated or truncated:
                break
        returns.append(total)
        lengths.append(n)
        env.close()
    return float(np.mean(returns)), float(np.mean(lengths))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path, help="a jis-train run folder")
    parser.add_argument("--out", type=Path, default=None, help="PNG (default: <run>/curve.png)")
    parser.add_argument("--baseline", type=float, nargs=2, metavar=("RETURN", "LENGTH"),
                        help="the zero-residual baseline on the fixed pushes")  # fmt: skip
    parser.add_argument("--shipped", type=int, default=None, metavar="STEP",
                        help="mark the step of the model that was shipped")  # fmt: skip
    parser.add_argument("--compute-baseline", action="store_true",
                        help="run the zero action on the evaluation episodes")  # fmt: skip
    args = parser.parse_args(argv)
    if not (args.run / "tb").is_dir():
        parser.error(f"{args.run} has no tb/ folder (not a jis-train run?)")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scalars, span_s = read_scalars(args.run)
    record_path = args.run / "training.json"
    record = json.loads(record_path.read_text()) if record_path.is_file() else {}
    baseline = args.baseline
    if baseline is None and args.compute_baseline:
        baseline = zero_residual_baseline(record.get("env_id", "jis_gym/HRP4PushRecovery-v1"))
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for ax, (rollout, evaluation, label) in zip(
        axes,
        [("rollout/ep_rew_mean", "eval/mean_reward", "episode return"),
         ("rollout/ep_len_mean", "eval/mean_ep_length", "episode length [decisions]")],
        strict=True,
    ):  # fmt: skip
        if rollout in scalars:
            ax.plot(*scalars[rollout], label="training rollouts (random pushes)", color="C0")
        if evaluation in scalars:
            ax.plot(*scalars[evaluation], "o-", label="evaluation (fixed episodes)", color="C1")
        if baseline is not None:
            value = baseline[0] if "return" in label else baseline[1]
            ax.axhline(value, color="C2", ls="--", label="zero residual (base + filter)")
        if args.shipped is not None:
            ax.axvline(args.shipped, color="C3", ls=":", label=f"shipped model ({args.shipped})")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("environment steps (0.1 s each)")
    steps = max((int(v[0][-1]) for v in scalars.values() if len(v[0])), default=0)
    # A run stopped before its end has no training.json yet: name it by its folder.
    title = (f"{record['algo'].upper()} seed {record['seed']}" if record else args.run.name)
    title += f": {steps} steps logged over {span_s / 60:.0f} min of wall time"
    fig.suptitle(title)
    fig.tight_layout()
    out = args.out or args.run / "curve.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f"learning curve: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
