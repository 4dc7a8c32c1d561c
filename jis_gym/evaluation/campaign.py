"""Campaigns of independent scenario runs in worker processes or on Ray, resumable.

Every finished run is appended at once, as one JSON line, to ``results.jsonl`` in the
output folder; a rerun of the same campaign skips every run whose settings hash
(:meth:`ScenarioConfig.key`) is already there. A run that raises is recorded with its
error (``"status": "error"``) and the campaign goes on. ``campaign.json`` holds the
resolved configuration, the package version, the backend and the command line. The runs
execute on local worker processes or on a Ray cluster (:mod:`jis_gym.evaluation.backends`).
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import sys
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from jis_gym.evaluation.backends import (
    DEFAULT_BACKEND,
    Backend,
    check_backend,
    execute_pending,
    joins_ray_cluster,
)
from jis_gym.evaluation.scenario import ScenarioConfig, json_safe
from jis_gym.sim.simulator import Push

__all__ = [
    "PAPER_PUSH_DIRECTIONS_DEG",
    "PAPER_PUSH_FORCES_N",
    "CampaignResult",
    "load_results",
    "max_sustained_force",
    "push_campaign_configs",
    "row_push",
    "run_campaign",
    "summarize_push_campaign",
    "write_push_summary",
]

RESULTS_FILE = "results.jsonl"
CAMPAIGN_FILE = "campaign.json"
#: Section VII-C: 12 directions every 30°, forces 30..180 N in 10 N steps.
PAPER_PUSH_DIRECTIONS_DEG: tuple[float, ...] = tuple(float(a) for a in range(0, 360, 30))
PAPER_PUSH_FORCES_N: tuple[float, ...] = tuple(float(f) for f in range(30, 181, 10))


def _default_run(config: ScenarioConfig) -> dict[str, Any]:
    from jis_gym.evaluation.scenario import run_scenario

    return run_scenario(config).metrics


def _execute(config_dict: dict[str, Any], run_fn: Callable | None) -> dict[str, Any]:
    """Worker body: never raises; returns the result row."""
    t0 = time.perf_counter()
    config = ScenarioConfig.from_dict(config_dict)
    row: dict[str, Any] = {"key": config.key(), "config": config.to_dict()}
    try:
        metrics = (run_fn or _default_run)(config)
        row.update(status="ok", metrics=json_safe(dict(metrics)), error=None)
    except Exception as exc:  # recorded, the campaign goes on
        row.update(
            status="error", metrics={"success": False},
            error=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc(),
        )  # fmt: skip
    row["wall_s"] = time.perf_counter() - t0
    row["pid"] = os.getpid()
    return row


def load_results(path: str | Path) -> list[dict[str, Any]]:
    """Rows of a ``results.jsonl`` file (a folder is read as its ``results.jsonl``).

    A truncated last line (an interrupted write) is ignored.
    """
    path = Path(path)
    if path.is_dir():
        path = path / RESULTS_FILE
    rows: list[dict[str, Any]] = []
    if not path.exists():
        return rows
    for line in path.read_text().splitlines():
        line = line.strip()
        if not line:
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return rows


@dataclass
class CampaignResult:
    """Outcome of :func:`run_campaign`: every row of the results file (old and new)."""

    out_dir: Path
    rows: list[dict[str, Any]]
    computed: int
    skipped: int
    errors: int

    @property
    def results_path(self) -> Path:
        return self.out_dir / RESULTS_FILE


def _package_version() -> str:
    try:
        from importlib.metadata import version

        return version("jis-gym")
    except Exception:
        import jis_gym

        return getattr(jis_gym, "__version__", "unknown")


def run_campaign(
    configs: Iterable[ScenarioConfig],
    out_dir: str | Path,
    *,
    workers: int | None = None,
    run_fn: Callable[[ScenarioConfig], dict[str, Any]] | None = None,
    progress: bool = True,
    retry_errors: bool = False,
    command_line: list[str] | None = None,
    campaign_info: dict[str, Any] | None = None,
    backend: Backend = DEFAULT_BACKEND,
    address: str | None = None,
) -> CampaignResult:
    """Run every configuration not yet in ``out_dir/results.jsonl``.

    Args:
        configs: the runs (duplicates by settings hash are run once).
        workers: worker processes (default: all available cores); 1 runs in this process.
            With ``backend="ray"``: the CPUs of a local Ray instance; ignored on a cluster.
        run_fn: ``config -> metrics dict`` (default: :func:`run_scenario`'s metrics); must be
            picklable (module level) when ``workers > 1`` or on Ray.
        retry_errors: recompute runs recorded with an error.
        command_line: recorded in ``campaign.json`` (default ``sys.argv``).
        campaign_info: extra resolved settings for ``campaign.json``.
        backend: ``"process"`` (local worker processes) or ``"ray"``
            (:func:`~jis_gym.evaluation.backends.execute_pending`); the rows are the same.
        address: the Ray cluster (``"auto"``, ``HOST:PORT``, ``ray://HOST:PORT``); None
            starts a local Ray instance. Only with ``backend="ray"``.

    Raises:
        ValueError: an unknown backend, an address without Ray, or Ray not installed.
    """
    check_backend(backend, address)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results_path = out / RESULTS_FILE
    unique: dict[str, ScenarioConfig] = {}
    for c in configs:
        unique.setdefault(c.key(), c)
    if workers is None:
        workers = (
            len(os.sched_getaffinity(0))
            if hasattr(os, "sched_getaffinity")
            else (os.cpu_count() or 1)
        )
    workers = max(1, int(workers))
    on_cluster = joins_ray_cluster(backend, address)

    existing = load_results(results_path)
    done: set[str] = set()
    for r in existing:
        if r.get("status") == "ok" or not retry_errors:
            done.add(r["key"])
    pending = [c for k, c in unique.items() if k not in done]
    skipped = len(unique) - len(pending)

    info = {
        "package": "jis-gym", "version": _package_version(),
        "command_line": list(command_line if command_line is not None else sys.argv),
        "python": sys.version.split()[0],
        "workers": None if on_cluster else workers,  # a cluster runs on all of its CPUs
        "runs": len(unique), "backend": backend, "address": address,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "resumed_with_done": skipped, **(campaign_info or {}),
        "configs": [c.to_dict() | {"key": k} for k, c in unique.items()],
    }  # fmt: skip
    (out / CAMPAIGN_FILE).write_text(json.dumps(json_safe(info), indent=1))

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(unique), initial=skipped, desc="campaign", unit="run",
                   dynamic_ncols=True, file=sys.stderr)  # fmt: skip
    computed = errors = 0
    new_rows: list[dict[str, Any]] = []

    def record(row: dict[str, Any]) -> None:
        nonlocal computed, errors
        with results_path.open("a") as f:
            f.write(json.dumps(json_safe(row)) + "\n")
            f.flush()
            os.fsync(f.fileno())
        new_rows.append(row)
        computed += 1
        errors += row.get("status") != "ok"
        if bar is not None:
            bar.set_postfix(errors=errors, refresh=False)
            bar.update(1)

    try:
        rows_done = execute_pending(pending, run_fn, backend=backend, address=address,
                                    workers=workers)  # fmt: skip
        with contextlib.closing(rows_done):  # closed early: unfinished runs are cancelled
            for row in rows_done:
                record(row)
    finally:
        if bar is not None:
            bar.close()
    rows = load_results(results_path)
    return CampaignResult(out_dir=out, rows=rows, computed=computed, skipped=skipped, errors=errors)


# ----------------------------------------------------------------------------- pushes
def push_campaign_configs(
    controllers: Iterable[str] = ("jis",),
    *,
    directions_deg: Iterable[float] = PAPER_PUSH_DIRECTIONS_DEG,
    forces_n: Iterable[float] = PAPER_PUSH_FORCES_N,
    push_time_s: float = 3.0,
    push_duration_s: float = 0.1,
    speed_mps: float = 0.2,
    num_steps: int = 8,
    gait: str = "push-recovery",
    **settings: Any,
) -> list[ScenarioConfig]:
    """The push-recovery grid (Section VII-C defaults): controllers × directions × forces.

    ``settings`` are further :class:`ScenarioConfig` fields shared by every run (``setup``,
    ``mpc`` and ``world`` changes; ``gait_config`` changes beside the speed and steps;
    ``policy``, which only the ``"jis-policy"`` rows take)."""
    gait_changes = {"velocity_mps": float(speed_mps), "num_steps": num_steps}
    gait_changes |= dict(settings.pop("gait_config", None) or {})
    policy = settings.pop("policy", None)
    return [
        ScenarioConfig(
            gait=gait, controller=ctrl, gait_config=gait_changes,
            push=Push(angle_deg=float(a), magnitude_n=float(f), start_s=float(push_time_s),
                      duration_s=float(push_duration_s)),
            policy=policy if ctrl == "jis-policy" else None, **settings,
        )  # fmt: skip
        for ctrl in controllers
        for a in directions_deg
        for f in forces_n
    ]


def row_push(row: dict[str, Any]) -> tuple[float, float] | None:
    """``(force [N], direction [deg] in [0, 360))`` of a result row's push, None without."""
    push = row["config"].get("push")
    if not push or float(push["magnitude_n"]) <= 0:
        return None
    return float(push["magnitude_n"]), float(push["angle_deg"]) % 360.0


def max_sustained_force(forces: list[float], successes: list[bool | None]) -> float | None:
    """The largest tested force below which (and at which) every tested force succeeded.

    ``forces`` ascending with their outcomes (None = not run yet, counted as not
    succeeded). E.g. ``[30, 40, 50, 60]`` with ``[ok, ok, fail, ok]`` gives 40: the
    success at 60 does not count since 50 failed. None when the smallest force fails.
    """
    order = np.argsort(forces)
    best = None
    for i in order:
        if successes[i] is not True:
            break
        best = float(forces[i])
    return best


def _fmt_key(x: float) -> str:
    return f"{float(x):g}"


def summarize_push_campaign(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per controller and direction: the success grid and the maximum sustained force.

    Runs that raised count as failures; forces not (yet) run count as failures too, and
    the direction is then flagged ``incomplete``.
    """
    grid: dict[str, dict[str, dict[str, bool | None]]] = {}
    forces_all: set[float] = set()
    dirs_all: set[float] = set()
    cells: dict[tuple[str, str, str], dict[str, Any]] = {}
    for r in rows:
        push = row_push(r)
        if push is None:
            continue
        ctrl, (f, a) = r["config"]["controller"], push
        forces_all.add(f)
        dirs_all.add(a)
        ok = r.get("status") == "ok" and bool(r.get("metrics", {}).get("success"))
        grid.setdefault(ctrl, {}).setdefault(_fmt_key(a), {})[_fmt_key(f)] = ok
        cells[(ctrl, _fmt_key(a), _fmt_key(f))] = r
    forces = sorted(forces_all)
    dirs = sorted(dirs_all)
    max_force: dict[str, dict[str, float | None]] = {}
    incomplete: dict[str, list[str]] = {}
    for ctrl, per_dir in grid.items():
        max_force[ctrl] = {}
        for a in map(_fmt_key, dirs):
            outcome = per_dir.get(a, {})
            succ = [outcome.get(_fmt_key(f)) for f in forces]
            if any(s is None for s in succ):
                incomplete.setdefault(ctrl, []).append(a)
            max_force[ctrl][a] = max_sustained_force(forces, succ)
    return {
        "definition": "max sustained force = the largest tested force such that every tested "
        "force up to and including it succeeded (runs that raised or are missing count as "
        "failures; null = the smallest tested force already failed)",
        "forces_n": forces, "directions_deg": dirs, "max_force": max_force,
        "success_grid": grid, "incomplete": incomplete,
        "_cells": cells,
    }  # fmt: skip


def write_push_summary(
    out_dir: str | Path, rows: list[dict[str, Any]] | None = None
) -> dict[str, Path]:
    """Write ``max_force.csv``, ``summary.json``, ``success_grid.csv`` and ``push_radial.png``."""
    from jis_gym.evaluation.plots import plot_push_radial

    out = Path(out_dir)
    rows = load_results(out) if rows is None else rows
    summary = summarize_push_campaign(rows)
    cells = summary.pop("_cells")
    paths = {
        "max_force_csv": out / "max_force.csv", "summary_json": out / "summary.json",
        "grid_csv": out / "success_grid.csv", "radial_png": out / "push_radial.png",
    }  # fmt: skip
    with paths["max_force_csv"].open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["controller", "direction_deg", "max_sustained_force_n", "tested", "succeeded",
                    "complete"])  # fmt: skip
        for ctrl, per_dir in summary["max_force"].items():
            for a, v in per_dir.items():
                g = summary["success_grid"][ctrl].get(a, {})
                value = "" if v is None else f"{v:g}"
                complete = a not in summary["incomplete"].get(ctrl, [])
                n_ok = sum(bool(x) for x in g.values())
                w.writerow([ctrl, a, value, len(g), n_ok, complete])
    with paths["grid_csv"].open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["controller", "direction_deg", "force_n", "success", "status", "fell_at_s",
                    "fall_reason", "error", "key"])  # fmt: skip
        for (ctrl, a, fo), r in sorted(
            cells.items(), key=lambda kv: (kv[0][0], float(kv[0][1]), float(kv[0][2]))
        ):
            m = r.get("metrics", {})
            w.writerow([ctrl, a, fo, bool(m.get("success")) and r.get("status") == "ok",
                        r.get("status"), m.get("fell_at_s"), m.get("fall_reason"),
                        r.get("error"), r.get("key")])  # fmt: skip
    paths["summary_json"].write_text(json.dumps(json_safe(summary), indent=1))
    plot_push_radial(summary, paths["radial_png"])
    return paths


def format_push_summary(summary: dict[str, Any]) -> str:
    """Table of the maximum sustained force per controller (rows) and direction."""
    dirs = [_fmt_key(a) for a in summary["directions_deg"]]
    lines = ["maximum sustained push force [N] per direction the push comes from [deg]",
             "(the largest tested force such that every tested force up to it succeeded; "
             "'-' = even the smallest failed, '*' = incomplete)",
             "controller " + " ".join(f"{a:>5}" for a in dirs)]  # fmt: skip
    for ctrl, per_dir in summary["max_force"].items():
        cells = []
        for a in dirs:
            v = per_dir.get(a)
            mark = "*" if a in summary["incomplete"].get(ctrl, []) else ""
            cells.append(f"{('-' if v is None else f'{v:g}') + mark:>5}")
        lines.append(f"{ctrl:<10} " + " ".join(cells))
    return "\n".join(lines)
