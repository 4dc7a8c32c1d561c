"""The gait experiments of the paper (Section VII-A/B) as one resumable campaign and a table.

For each controller: the standard, long-step and short-step gaits; for JIS-MPC also the
two ablations, the long-step gait without joint-limit constraints (the paper: it fails
through the knee singularity) and the short-step gait tracking the ZMP-box centre instead
of the feasibility-region centre (the paper: the torso tilts backwards). The runs go
through :func:`~jis_gym.evaluation.campaign.run_campaign` (``results.jsonl``, resume,
rows for runs that raised); each run also writes its footsteps/CoM/ZMP plot.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from jis_gym.evaluation import scenario as _scenario
from jis_gym.evaluation.backends import DEFAULT_BACKEND, Backend
from jis_gym.evaluation.campaign import load_results, run_campaign
from jis_gym.evaluation.scenario import ScenarioConfig
from jis_gym.setups import DEFAULT_SETUP, SetupName

__all__ = [
    "GAIT_TABLE_FILE",
    "format_gait_table",
    "gait_table_configs",
    "run_gait_scenario",
    "run_gait_table",
    "scenario_label",
    "write_gait_table",
]

GAIT_TABLE_FILE = "gait_table.md"
PLOTS_DIR = "plots"
#: The gaits every controller walks; the ablations JIS-MPC adds.
GAITS: tuple[str, ...] = ("standard", "long-step", "short-step")
ABLATIONS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("long-step", {"joint_limits": False}),
    ("short-step", {"tracking": "zmp"}),
)  # (gait, MPCConfig changes)
ABLATION_CONTROLLER = "jis"


def scenario_label(config: dict[str, Any] | ScenarioConfig) -> str:
    """``"long-step, no joint limits"`` etc. from the settings (without the controller)."""
    c = config if isinstance(config, ScenarioConfig) else ScenarioConfig.from_dict(config)
    parts = [c.gait]
    if c.mpc.tracking != "feasibility":
        parts.append(f"{c.mpc.tracking.upper()}-centre tracking")
    if not c.mpc.joint_limits:
        parts.append("no joint limits")
    if c.push is not None:
        parts.append(f"push {c.push.magnitude_n:g} N from {c.push.angle_deg:g}°")
    return ", ".join(parts)


def gait_table_configs(
    controllers: Iterable[str] = ("jis", "ismpc"), *, num_steps: int | None = None,
    setup: SetupName = DEFAULT_SETUP, policy: str | None = None,
) -> list[ScenarioConfig]:  # fmt: skip
    """The gait-table runs: every controller × :data:`GAITS`, then JIS-MPC's ablations,
    all in the loop ``setup``; ``policy``: the ``"jis-policy"`` runs' (None: shipped)."""
    gait_changes = {} if num_steps is None else {"num_steps": num_steps}
    runs = []
    for ctrl in controllers:  # each controller's gaits, JIS-MPC's ablations after its own
        runs += [(ctrl, gait, {}) for gait in GAITS]
        if ctrl == ABLATION_CONTROLLER:
            runs += [(ctrl, gait, mpc) for gait, mpc in ABLATIONS]
    configs = [
        ScenarioConfig(gait=gait, controller=ctrl, setup=setup, gait_config=gait_changes,
                       mpc=mpc, policy=policy if ctrl == "jis-policy" else None)  # fmt: skip
        for ctrl, gait, mpc in runs
    ]
    return [
        dataclasses.replace(c, name=f"{c.controller}: {scenario_label(c)}") for c in configs
    ]


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", text).strip("-").lower()


def plot_filename(config: ScenarioConfig) -> str:
    return f"{_slug(config.controller)}_{_slug(scenario_label(config))}_{config.key()[:8]}.png"


def _signed_pitch_metrics(result) -> dict[str, Any]:
    """Torso pitch with its sign (positive = leaning forward), which ``compute_metrics`` drops."""
    pitch = np.asarray(result.log.torso_pitch, dtype=float)
    if pitch.size == 0:
        return {"torso_pitch_mean_deg": None, "torso_pitch_min_deg": None,
                "torso_pitch_max_signed_deg": None}  # fmt: skip
    return {
        "torso_pitch_mean_deg": math.degrees(float(np.mean(pitch))),
        "torso_pitch_min_deg": math.degrees(float(np.min(pitch))),
        "torso_pitch_max_signed_deg": math.degrees(float(np.max(pitch))),
    }


def run_gait_scenario(config: ScenarioConfig, plot_dir: str | None = None) -> dict[str, Any]:
    """Campaign worker: run ``config``, write its plot into ``plot_dir``, return the metrics."""
    result = _scenario.run_scenario(config)
    metrics = dict(result.metrics)
    metrics.update(_signed_pitch_metrics(result))
    metrics.update({f"timing_{k}": v for k, v in result.timings.items()})
    if plot_dir is not None:
        from jis_gym.evaluation.plots import plot_scenario

        path = Path(plot_dir) / plot_filename(config)
        try:
            plot_scenario(result, path)
            metrics["plot"] = f"{PLOTS_DIR}/{path.name}"
        except Exception as exc:  # a plot is not worth losing the run for
            metrics["plot_error"] = f"{type(exc).__name__}: {exc}"
    return metrics


# ----------------------------------------------------------------------------- table
def _f(value: Any, spec: str = ".2f", unit: str = "") -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        if isinstance(value, float) and not math.isfinite(value):
            return "–"
        return f"{value:{spec}}{unit}"
    return str(value)


def row_success(row: dict[str, Any]) -> bool:
    return row.get("status") == "ok" and bool(row.get("metrics", {}).get("success"))


def _ordered(rows: list[dict[str, Any]], configs: list[ScenarioConfig] | None) -> list[dict]:
    if configs is None:
        return list(rows)
    by_key = {r["key"]: r for r in rows}
    return [by_key[c.key()] for c in configs if c.key() in by_key]


def format_gait_table(
    rows: list[dict[str, Any]], configs: list[ScenarioConfig] | None = None
) -> str:
    """Markdown table of the gait runs (in ``configs`` order when given)."""
    header = ["controller", "scenario", "success", "fell at [s]", "steps", "distance [m]",
              "mean speed [m/s]", "ZMP inside", "max torso pitch [°]", "arm swing [°]",
              "arm phase (corr.)", "QP failures", "MPC median [ms]", "MPC p95 [ms]"]  # fmt: skip
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in _ordered(rows, configs):
        c, m = r["config"], r.get("metrics", {})
        if r.get("status") != "ok":
            err = str(r.get("error") or "error").replace("|", "/").splitlines()[0][:80]
            cells = [c["controller"], scenario_label(c), f"**error**: {err}"] + ["–"] * 11
        else:
            success = "yes" if m.get("success") else f"**no** ({m.get('fall_reason') or '?'})"
            if m.get("success") and m.get("completed_plan") is False:
                success = "yes (capped run)"
            pitch = _f(m.get("torso_pitch_max_deg"), ".1f")
            if m.get("torso_pitch_mean_deg") is not None:
                pitch += f" (mean {m['torso_pitch_mean_deg']:+.1f})"
            phase = str(m.get("arm_swing_phase", "–"))
            if m.get("arm_hip_correlation") is not None:
                phase += f" ({m['arm_hip_correlation']:+.2f})"
            steps = f"{m.get('steps_completed', '–')}/{m.get('steps_planned', '–')}"
            cells = [
                c["controller"], scenario_label(c), success, _f(m.get("fell_at_s")), steps,
                _f(m.get("distance_m")), _f(m.get("mean_speed_mps"), ".3f"),
                _f(m.get("zmp_inside_fraction"), ".1%"), pitch,
                _f(m.get("arm_swing_amplitude_deg"), ".1f"), phase,
                _f(m.get("qp_failures"), "d"),
                _f(m.get("mpc_ms_median"), ".1f"), _f(m.get("mpc_ms_p95"), ".1f"),
            ]  # fmt: skip
        lines.append("| " + " | ".join(str(x) for x in cells) + " |")
    return "\n".join(lines)


def gait_table_markdown(
    rows: list[dict[str, Any]],
    configs: list[ScenarioConfig] | None = None,
    *,
    image_prefix: str = "",
    heading_level: int = 1,
) -> str:
    """The table, its legend and the per-run plots as one Markdown document."""
    h = "#" * heading_level
    out = [
        f"{h} Gait experiments (paper Section VII-A/B)",
        "",
        format_gait_table(rows, configs),
        "",
        "Success: no fall (CoM above 0.5 m, torso tilt below 45°, only the soles touching the "
        "floor) until the plan's end + 1 s. Distance and speed: CoM displacement in the "
        "horizontal plane. ZMP inside: fraction of the ticks with contact whose measured ZMP "
        "lies in the support polygon. Torso pitch: max |pitch|, in brackets the mean with "
        "its sign (positive = leaning forward, negative = backwards). Arm swing: half the "
        "shoulder-pitch range; phase from the correlation with the same-side hip pitch "
        "(negative = in opposition). MPC time: one controller iteration.",
        "",
        f"{h}# Plots",
        "",
    ]
    for r in _ordered(rows, configs):
        c, m = r["config"], r.get("metrics", {})
        title = f"{c['controller']}: {scenario_label(c)}"
        if m.get("plot"):
            out += [f"**{title}**", "", f"![{title}]({image_prefix}{m['plot']})", ""]
        elif r.get("status") != "ok":
            out += [f"**{title}**: no plot (the run raised: {r.get('error')})", ""]
        else:
            out += [f"**{title}**: no plot ({m.get('plot_error', 'not written')})", ""]
    return "\n".join(out)


def write_gait_table(
    out_dir: str | Path,
    rows: list[dict[str, Any]] | None = None,
    configs: list[ScenarioConfig] | None = None,
) -> Path:
    out = Path(out_dir)
    rows = load_results(out) if rows is None else rows
    path = out / GAIT_TABLE_FILE
    path.write_text(gait_table_markdown(rows, configs) + "\n")
    return path


def run_gait_table(
    controllers: Iterable[str],
    out_dir: str | Path,
    *,
    workers: int | None = None,
    num_steps: int | None = None,
    progress: bool = True,
    retry_errors: bool = False,
    command_line: list[str] | None = None,
    run_fn: Callable[[ScenarioConfig], dict[str, Any]] | None = None,
    setup: SetupName = DEFAULT_SETUP,
    backend: Backend = DEFAULT_BACKEND,
    address: str | None = None,
    policy: str | None = None,
) -> tuple[list[dict[str, Any]], list[ScenarioConfig], Path]:
    """Run (or resume) the gait table in ``out_dir``; returns its rows, configs and the .md.

    ``backend`` and ``address``: where the runs execute, as for :func:`run_campaign`. The
    per-run plots are written by the workers, so on a multi-machine Ray cluster ``out_dir``
    has to be a folder every node sees (a shared file system) for them to land there.
    """
    out = Path(out_dir)
    configs = gait_table_configs(controllers, num_steps=num_steps, setup=setup, policy=policy)
    plot_dir = out / PLOTS_DIR
    plot_dir.mkdir(parents=True, exist_ok=True)
    fn = run_fn or functools.partial(run_gait_scenario, plot_dir=str(plot_dir))
    info = {"campaign": "gait-table", "controllers": list(controllers), "num_steps": num_steps,
            "setup": setup}  # fmt: skip
    res = run_campaign(
        configs, out, workers=workers, run_fn=fn, progress=progress,
        retry_errors=retry_errors, command_line=command_line, campaign_info=info,
        backend=backend, address=address,
    )  # fmt: skip
    keys = {c.key() for c in configs}
    rows = [r for r in res.rows if r["key"] in keys]
    # the last row of a key wins (a retried error is appended after the old one)
    rows = list({r["key"]: r for r in rows}.values())
    return rows, configs, write_gait_table(out, rows, configs)
