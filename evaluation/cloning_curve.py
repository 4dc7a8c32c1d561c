"""Learning curve of behaviour-cloned residuals (``jis-train --algo bc``): the fit's losses,
and the push grid against the number of episodes searched.

Each run folder holds ``training.json`` (written by ``jis-train --algo bc``) and,
optionally, ``grid/`` (``jis-eval push-campaign --controller jis-policy --policy
RUN/policy_final --out RUN/grid``). The left panel shows the last run's training and
validation loss per epoch, the right one each run's mean maximum force on the grid and the
pushes it survived, against its number of searched episodes, each marked with the number of
networks its policy averages (``cloning.members``).

    python evaluation/cloning_curve.py --runs RUN [RUN ...] --out docs/learning_curve_bc.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from jis_gym.evaluation.campaign import load_results, summarize_push_campaign


def _members(record: dict) -> int:
    """Networks in the run's policy (``cloning.members``, 1 if the file predates it)."""
    return int(record.get("hyperparams", {}).get("cloning", {}).get("members", 1))


def grid_figures(folder: Path) -> tuple[float, int] | None:
    """(mean maximum sustained force [N], pushes survived) of the jis-policy campaign in
    ``folder`` (None if there is none)."""
    if not (folder / "results.jsonl").is_file():
        return None
    summary = summarize_push_campaign(load_results(folder))
    maxima = summary["max_force"].get("jis-policy", {})
    grid = summary["success_grid"].get("jis-policy", {})
    if not maxima:
        return None
    survived = sum(bool(ok) for forces in grid.values() for ok in forces.values())
    mean = sum(m or 0.0 for m in maxima.values()) / len(maxima)  # "-" (None) counts as 0
    return mean, survived


def main(argv: list[str] | None = None) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, nargs="+", required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--reference", type=float, nargs=2, default=(66.0, 71.0),
                        metavar=("MEAN_N", "SURVIVED"),
                        help="jis-adapt's grid mean and pushes survived (drawn dashed)")
    args = parser.parse_args(argv)
    records = []
    for run in args.runs:
        path = run / "training.json"
        if not path.is_file():
            parser.error(f"{path} does not exist (not a jis-train --algo bc run)")
        record = json.loads(path.read_text())
        # Episodes searched: round 0's, and a second round's (refine_episodes) if any.
        record["searched"] = record["timesteps"] + sum(
            record.get("demonstrations_round1", {}).values())  # fmt: skip
        records.append((record, grid_figures(run / "grid")))
    fig, (ax_loss, ax_grid) = plt.subplots(1, 2, figsize=(10, 3.8))
    history = records[-1][0]["fit"]["loss_history"]
    ax_loss.plot(history["train"], label="training")
    ax_loss.plot(history["validation"], label="validation (held-out episodes)")
    ax_loss.axvline(records[-1][0]["fit"]["best_epoch"], color="0.5", ls=":", label="kept")
    ax_loss.set(xlabel="epoch", ylabel="weighted squared error", yscale="log",
                title=f"fit on {records[-1][0]['searched']} episodes"
                + (f" (member 0 of {last})" if (last := _members(records[-1][0])) > 1 else ""))
    ax_loss.legend(fontsize=8)
    points = sorted((r["searched"], g, _members(r)) for r, g in records if g is not None)
    if points:
        episodes = [p[0] for p in points]
        ax_grid.plot(episodes, [p[1][0] for p in points], "o", label="grid mean [N]")
        ax_grid.plot(episodes, [p[1][1] for p in points], "s", label="pushes survived, of 192")
        for n, (mean, _), members in points:  # how many networks each policy averages
            ax_grid.annotate(f"{members} fit{'s' if members > 1 else ''}", (n, mean),
                             textcoords="offset points", xytext=(4, 6), fontsize=7)
        ax_grid.axhline(args.reference[0], color="C0", ls="--", lw=0.8, label="jis-adapt mean")
        ax_grid.axhline(args.reference[1], color="C1", ls="--", lw=0.8,
                        label="jis-adapt survived")  # fmt: skip
    ax_grid.set(xlabel="episodes searched", title="the paper's push grid")
    ax_grid.legend(fontsize=8)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
