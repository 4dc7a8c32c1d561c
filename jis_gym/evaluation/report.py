"""One evaluation report: push campaign, gait table, compute benchmark, videos -> report.md.

Every stage lives in its own subfolder of the output folder and resumes from what is
already there: ``push-campaign/`` and ``gait-table/`` are campaign folders
(``results.jsonl``), ``videos/`` keeps the MP4s with ``videos.json`` (a video whose file
exists is not rendered again). ``report.md`` is rewritten from all of it each time.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from jis_gym.evaluation import scenario as _scenario
from jis_gym.evaluation.backends import DEFAULT_BACKEND, Backend, check_backend
from jis_gym.evaluation.campaign import (
    PAPER_PUSH_DIRECTIONS_DEG,
    PAPER_PUSH_FORCES_N,
    push_campaign_configs,
    row_push,
    run_campaign,
    summarize_push_campaign,
    write_push_summary,
)
from jis_gym.evaluation.gait_table import (
    gait_table_markdown,
    row_success,
    run_gait_table,
    scenario_label,
)
from jis_gym.evaluation.scenario import ScenarioConfig, json_safe
from jis_gym.setups import DEFAULT_SETUP, SetupName

__all__ = [
    "QUICK_PUSH_DIRECTIONS_DEG",
    "QUICK_PUSH_FORCES_N",
    "REPORT_FILE",
    "compare_push",
    "compute_benchmark",
    "paper_comparison",
    "pick_push_examples",
    "run_report",
]

REPORT_FILE = "report.md"
PUSH_DIR, GAIT_DIR, VIDEO_DIR = "push-campaign", "gait-table", "videos"
CONTROL_PERIOD_MS = 10.0
#: ``--quick``: directions every 90°, forces 30..180 every 30 N.
QUICK_PUSH_DIRECTIONS_DEG: tuple[float, ...] = (0.0, 90.0, 180.0, 270.0)
QUICK_PUSH_FORCES_N: tuple[float, ...] = (30.0, 60.0, 90.0, 120.0, 150.0, 180.0)
REFERENCE, BASELINE = "jis", "ismpc"


def _say(log: Callable[[str], None] | None, text: str) -> None:
    if log is not None:
        log(text)


def _fmt(value: Any, spec: str = ".1f", unit: str = "") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value:{spec}}{unit}" if isinstance(value, (int, float)) else str(value)


def _find(rows: list[dict], controller: str, gait: str, **mpc: Any) -> dict | None:
    """The row of ``controller`` walking ``gait`` with the MPC settings ``mpc`` (the others:
    feasibility tracking, joint limits on)."""
    wanted = {"tracking": "feasibility", "joint_limits": True} | mpc
    for r in rows:
        c = r["config"]
        if (
            c["controller"] == controller
            and c["gait"] == gait
            and all(c["mpc"].get(k) == v for k, v in wanted.items())
        ):
            return r
    return None


# ----------------------------------------------------------------------------- pushes
def compare_push(summary: dict[str, Any], reference: str, baseline: str) -> dict[str, Any] | None:
    """Per direction: the reference's max sustained force minus the baseline's (None = 0)."""
    mf = summary.get("max_force", {})
    if reference not in mf or baseline not in mf:
        return None
    diffs: dict[str, float] = {}
    for a in mf[reference]:
        if a in mf[baseline]:
            diffs[a] = (mf[reference][a] or 0.0) - (mf[baseline][a] or 0.0)
    if not diffs:
        return None
    third = {a: d for a, d in diffs.items() if 180.0 < float(a) < 270.0} or {
        a: d for a, d in diffs.items() if 180.0 <= float(a) <= 270.0
    }
    rest = [d for a, d in diffs.items() if a not in third]
    best = max(diffs, key=lambda a: diffs[a])
    return {
        "diff": diffs,
        "larger": sorted((a for a, d in diffs.items() if d > 0), key=float),
        "equal": sorted((a for a, d in diffs.items() if d == 0), key=float),
        "smaller": sorted((a for a, d in diffs.items() if d < 0), key=float),
        "best_direction": best,
        "third_quadrant_mean": float(np.mean(list(third.values()))) if third else None,
        "third_quadrant_dirs": sorted(third, key=float),
        "other_mean": float(np.mean(rest)) if rest else None,
    }


def pick_push_examples(
    rows: list[dict[str, Any]], controller: str
) -> tuple[dict | None, dict | None]:
    """The survived push with the largest force and the failed push with the smallest force.

    Only pushes that ran (``status == "ok"``) count; a run that raised is neither.
    """
    pushes = [
        r for r in rows
        if r["config"]["controller"] == controller and r.get("status") == "ok"
        and row_push(r) is not None
    ]  # fmt: skip
    survived = [r for r in pushes if r.get("metrics", {}).get("success")]
    failed = [r for r in pushes if not r.get("metrics", {}).get("success")]

    def force(r):
        return row_push(r)

    s = max(survived, key=force) if survived else None
    f = min(failed, key=force) if failed else None
    return s, f


def push_table_markdown(summary: dict[str, Any]) -> str:
    dirs = [f"{float(a):g}" for a in summary["directions_deg"]]
    lines = ["| controller | " + " | ".join(f"{a}°" for a in dirs) + " |",
             "|---|" + "---|" * len(dirs)]  # fmt: skip
    for ctrl, per_dir in summary["max_force"].items():
        cells = []
        for a in dirs:
            v = per_dir.get(a)
            mark = "\\*" if a in summary["incomplete"].get(ctrl, []) else ""
            cells.append(("–" if v is None else f"{v:g}") + mark)
        lines.append(f"| {ctrl} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- compute
def compute_benchmark(
    gait_rows: list[dict[str, Any]], controllers: Iterable[str]
) -> dict[str, dict[str, Any]]:
    """MPC iteration time and the closed-loop real-time factor on the standard gait."""
    out: dict[str, dict[str, Any]] = {}
    for ctrl in controllers:
        r = _find(gait_rows, ctrl, "standard")
        if r is None or r.get("status") != "ok":
            out[ctrl] = {"available": False,
                         "note": "no standard-gait run" if r is None
                         else f"standard-gait run raised: {r.get('error')}"}  # fmt: skip
            continue
        m = r["metrics"]
        dur, wall = m.get("duration_s"), m.get("wall_time_s")
        out[ctrl] = {
            "available": True,
            "mpc_ms_median": m.get("mpc_ms_median"),
            "mpc_ms_p95": m.get("mpc_ms_p95"),
            "tick_ms_median": m.get("tick_ms_median"),
            "real_time_factor_loop": m.get("real_time_factor"),
            "real_time_factor_total": (dur / wall) if dur and wall else None,
            "simulated_s": dur,
            "ticks": m.get("ticks"),
            "within_period": (
                m.get("mpc_ms_p95") is not None and m["mpc_ms_p95"] <= CONTROL_PERIOD_MS
            ),  # fmt: skip
        }
    return out


def benchmark_markdown(bench: dict[str, dict[str, Any]]) -> str:
    lines = ["| controller | MPC median [ms] | MPC p95 [ms] | tick median [ms] | "
             "real-time factor (loop) | real-time factor (incl. setup) | p95 within 10 ms |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for ctrl, b in bench.items():
        if not b["available"]:
            lines.append(f"| {ctrl} | {b['note']} | – | – | – | – | – |")
            continue
        lines.append(
            f"| {ctrl} | {_fmt(b['mpc_ms_median'], '.2f')} | {_fmt(b['mpc_ms_p95'], '.2f')} | "
            f"{_fmt(b['tick_ms_median'], '.2f')} | {_fmt(b['real_time_factor_loop'], '.2f')} | "
            f"{_fmt(b['real_time_factor_total'], '.2f')} | "
            f"{'yes' if b['within_period'] else 'no'} |"
        )
    return "\n".join(lines)


# ----------------------------------------------------------------------------- paper
def _outcome(r: dict | None) -> str:
    if r is None:
        return "not run"
    if r.get("status") != "ok":
        return f"raised ({r.get('error')})"
    m = r["metrics"]
    steps = f"{m.get('steps_completed')}/{m.get('steps_planned')} steps landed"
    if m.get("success"):
        what = "walked" if _walked(r) else "no fall but did not land every step"
        return f"{what} ({steps}, {_fmt(m.get('distance_m'), '.2f')} m)"
    return f"fell at {_fmt(m.get('fell_at_s'), '.2f')} s ({m.get('fall_reason')}; {steps})"


def _walked(r: dict | None) -> bool:
    """No fall and every planned step landed."""
    if r is None or not row_success(r):
        return False
    m = r["metrics"]
    return m.get("steps_completed") is not None and m.get("steps_completed") == m.get(
        "steps_planned"
    )


def paper_comparison(
    push_summary: dict[str, Any] | None, gait_rows: list[dict[str, Any]],
    reference: str = REFERENCE, baseline: str | None = BASELINE,
) -> list[dict[str, str]]:  # fmt: skip
    """One entry per claim of the paper: what it reports, what we measured, agreement."""
    items: list[dict[str, str]] = []

    def add(experiment, paper, measured, agrees):
        verdict = {True: "agrees", False: "**differs**", None: "not measured"}[agrees]
        items.append({"experiment": experiment, "paper": paper, "measured": measured,
                      "verdict": verdict})  # fmt: skip

    # standard gait
    r = _find(gait_rows, reference, "standard")
    paper = ("walks; arm swing in opposition to the legs emerges from minimising the "
             "angular momentum l_z")  # fmt: skip
    if r is None or r.get("status") != "ok":
        add("standard gait", paper, _outcome(r), None if r is None else False)
    else:
        m = r["metrics"]
        swing = (
            f"arm swing {_fmt(m.get('arm_swing_amplitude_deg'))}° amplitude, "
            f"{m.get('arm_swing_phase')} (corr {_fmt(m.get('arm_hip_correlation'), '+.2f')})"
        )
        ok = _walked(r) and m.get("arm_swing_phase") == "in opposition"
        add("standard gait", paper, f"{_outcome(r)}; {swing}", ok)

    # long step with and without joint limits
    with_jl = _find(gait_rows, reference, "long-step")
    without = _find(gait_rows, reference, "long-step", joint_limits=False)
    paper = "walks with the joint-limit constraints; fails without them (knee singularity)"
    if with_jl is None and without is None:
        add("long-step gait", paper, "not run", None)
    else:
        measured = f"with limits: {_outcome(with_jl)}; without: {_outcome(without)}"
        if without is not None and without.get("status") == "ok" and not row_success(without):
            knee = without["metrics"].get("max_joint_limit_violation_rad")
            measured += f" (max joint-limit violation {_fmt(knee, '.3f')} rad)"
        agrees = (None if with_jl is None or without is None
                  else _walked(with_jl) and not _walked(without))  # fmt: skip
        if with_jl is not None and without is not None and not _walked(with_jl) \
                and not _walked(without):  # fmt: skip
            measured += " — both fail, so the ablation does not isolate the joint limits"
        add("long-step gait", paper, measured, agrees)

    # short step, feasibility vs ZMP-centre tracking
    feas = _find(gait_rows, reference, "short-step")
    zmp = _find(gait_rows, reference, "short-step", tracking="zmp")
    paper = ("natural gait tracking the feasibility-region centre; the torso tilts backwards "
             "tracking the ZMP-box centre")  # fmt: skip
    if feas is None and zmp is None:
        add("short-step gait", paper, "not run", None)
    else:

        def pitch(r):
            if r is None or r.get("status") != "ok":
                return None
            return r["metrics"].get("torso_pitch_mean_deg")

        pf, pz = pitch(feas), pitch(zmp)
        measured = (f"feasibility tracking: {_outcome(feas)}, mean torso pitch "
                    f"{_fmt(pf, '+.1f')}°; ZMP tracking: {_outcome(zmp)}, mean torso pitch "
                    f"{_fmt(pz, '+.1f')}° (negative = backwards)")  # fmt: skip
        agrees = None
        if feas is not None and zmp is not None:
            agrees = bool(_walked(feas) and pf is not None and pz is not None
                          and pz < pf and pz < 0)  # fmt: skip
        add("short-step gait", paper, measured, agrees)

    # pushes
    paper = ("JIS-MPC sustains larger pushes than IS-MPC in every direction, most clearly "
             "from the rear-right (3rd quadrant)")  # fmt: skip
    cmp = None
    if push_summary is not None and baseline is not None:
        cmp = compare_push(push_summary, reference, baseline)
    if cmp is None:
        add("push recovery", paper,
            f"no comparison ({reference} and {baseline or 'a baseline'} not both in the campaign)",
            None)  # fmt: skip
    else:
        n = len(cmp["diff"])
        measured = (f"{reference} larger in {len(cmp['larger'])}/{n} directions, equal in "
                    f"{len(cmp['equal'])}, smaller in {len(cmp['smaller'])}"
                    + (f" ({', '.join(a + '°' for a in cmp['smaller'])})" if cmp["smaller"]
                       else "")
                    + f"; largest margin from {cmp['best_direction']}° "
                    f"({cmp['diff'][cmp['best_direction']]:+g} N); mean margin in the 3rd "
                    f"quadrant {_fmt(cmp['third_quadrant_mean'], '+.0f')} N vs "
                    f"{_fmt(cmp['other_mean'], '+.0f')} N elsewhere")  # fmt: skip
        if push_summary.get("incomplete"):
            measured += " (some directions incomplete)"
        every = len(cmp["larger"]) == n
        third = (cmp["third_quadrant_mean"] is not None and cmp["other_mean"] is not None
                 and cmp["third_quadrant_mean"] > cmp["other_mean"])  # fmt: skip
        if baseline != BASELINE:
            measured += f" (baseline here is {baseline!r}, not IS-MPC)"
        add("push recovery", paper, measured, every and third)
    return items


def comparison_markdown(items: list[dict[str, str]]) -> str:
    lines = ["| experiment | paper reports | measured here | verdict |", "|---|---|---|---|"]
    for it in items:
        cells = [it[k].replace("|", "/") for k in ("experiment", "paper", "measured", "verdict")]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- videos
def _video_config(row: dict[str, Any]) -> ScenarioConfig:
    return ScenarioConfig.from_dict(row["config"])


def make_videos(
    jobs: list[tuple[str, ScenarioConfig | None, str]], video_dir: Path,
    log: Callable[[str], None] | None = print,
) -> list[dict[str, Any]]:  # fmt: skip
    """Render each ``(name, config or None, note)``; reuse videos already in ``video_dir``."""
    video_dir.mkdir(parents=True, exist_ok=True)
    index_path = video_dir / "videos.json"
    index: dict[str, Any] = {}
    if index_path.exists():
        try:
            index = json.loads(index_path.read_text())
        except json.JSONDecodeError:
            index = {}
    entries = []
    for name, config, note in jobs:
        entry: dict[str, Any] = {"name": name, "note": note}
        if config is None:
            entry["status"] = "skipped"
            entries.append(entry)
            _say(log, f"  video {name}: skipped ({note})")
            continue
        path = video_dir / f"{name}.mp4"
        entry.update(config=config.to_dict(), key=config.key(), file=f"{VIDEO_DIR}/{path.name}",
                     label=f"{config.controller}: {scenario_label(config)}")  # fmt: skip
        old = index.get(name)
        if path.exists() and path.stat().st_size > 0 and old and old.get("key") == config.key():
            entry.update(status="ok", metrics=old.get("metrics", {}), reused=True)
            _say(log, f"  video {name}: reused {path}")
        else:
            _say(log, f"  video {name}: rendering {entry['label']} -> {path}")
            t0 = time.perf_counter()
            try:
                res = _scenario.run_scenario(config, video_path=path)
                m = res.metrics
                entry.update(status="ok", metrics={
                    k: m.get(k) for k in ("success", "fell_at_s", "fall_reason", "duration_s")
                })  # fmt: skip
            except Exception as exc:
                entry.update(status="error", error=f"{type(exc).__name__}: {exc}")
                _say(log, f"  video {name}: failed ({entry['error']})")
            entry["wall_s"] = time.perf_counter() - t0
        index[name] = {k: v for k, v in entry.items() if k != "note"}
        index_path.write_text(json.dumps(json_safe(index), indent=1))
        entries.append(entry)
    return entries


def videos_markdown(entries: list[dict[str, Any]]) -> str:
    lines = []
    for e in entries:
        if e["status"] == "skipped":
            lines.append(f"- **{e['name']}**: no video — {e['note']}.")
        elif e["status"] == "error":
            lines.append(f"- **{e['name']}** ({e['label']}): rendering failed: {e['error']}.")
        else:
            m = e.get("metrics", {})
            outcome = ("no fall" if m.get("success")
                       else f"fell at {_fmt(m.get('fell_at_s'), '.2f')} s")  # fmt: skip
            lines.append(f"- **{e['name']}** ({e['label']}): [{e['file']}]({e['file']}) — "
                         f"{outcome} in the video run. {e['note']}")  # fmt: skip
    return "\n".join(lines)


# ----------------------------------------------------------------------------- report
def report_push_configs(
    controllers: Iterable[str], *, quick: bool = False,
    directions: Iterable[float] | None = None, forces: Iterable[float] | None = None,
    num_steps: int = 8, setup: SetupName = DEFAULT_SETUP, policy: str | None = None,
) -> list[ScenarioConfig]:  # fmt: skip
    dirs = (
        directions
        if directions is not None
        else (QUICK_PUSH_DIRECTIONS_DEG if quick else PAPER_PUSH_DIRECTIONS_DEG)
    )
    fs = forces if forces is not None else (QUICK_PUSH_FORCES_N if quick else PAPER_PUSH_FORCES_N)
    return push_campaign_configs(list(controllers), directions_deg=list(dirs),
                                 forces_n=list(fs), num_steps=num_steps,
                                 setup=setup, policy=policy)  # fmt: skip


def run_report(
    out_dir: str | Path,
    *,
    controllers: Iterable[str] = (REFERENCE, BASELINE),
    quick: bool = False,
    workers: int | None = None,
    gait_steps: int | None = None,
    push_steps: int = 8,
    directions: Iterable[float] | None = None,
    forces: Iterable[float] | None = None,
    videos: bool = True,
    progress: bool = True,
    retry_errors: bool = False,
    command_line: list[str] | None = None,
    push_run_fn: Callable[[ScenarioConfig], dict[str, Any]] | None = None,
    log: Callable[[str], None] | None = print,
    setup: SetupName = DEFAULT_SETUP,
    backend: Backend = DEFAULT_BACKEND,
    address: str | None = None,
    policy: str | None = None,
) -> Path:
    """Run (or resume) every stage in ``out_dir`` and write ``out_dir/report.md``; every run
    closes the loop as the named ``setup`` (:data:`jis_gym.setups.LOOP_SETUPS`). The push
    campaign and the gait table run on ``backend`` (at ``address``), as in
    :func:`run_campaign`; the videos are rendered here."""
    check_backend(backend, address)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    controllers = list(controllers)
    cmd = list(command_line if command_line is not None else sys.argv)
    t_start = time.perf_counter()

    # 1. push campaign
    push_configs = report_push_configs(controllers, quick=quick, directions=directions,
                                       forces=forces, num_steps=push_steps,
                                       setup=setup, policy=policy)  # fmt: skip
    dirs = sorted({c.push.angle_deg for c in push_configs})
    fs = sorted({c.push.magnitude_n for c in push_configs})
    _say(log, f"[1/4] push campaign: {len(push_configs)} runs ({len(controllers)} controllers × "
              f"{len(dirs)} directions × {len(fs)} forces) in {out / PUSH_DIR}")  # fmt: skip
    info = {"campaign": "push-recovery", "controllers": controllers, "directions_deg": dirs,
            "forces_n": fs, "num_steps": push_steps, "quick": quick, "setup": setup}  # fmt: skip
    res = run_campaign(push_configs, out / PUSH_DIR, workers=workers, run_fn=push_run_fn,
                       progress=progress, retry_errors=retry_errors, command_line=cmd,
                       campaign_info=info, backend=backend, address=address)  # fmt: skip
    keys = {c.key() for c in push_configs}
    push_rows = list({r["key"]: r for r in res.rows if r["key"] in keys}.values())
    _say(log, f"      {res.skipped} already done, {res.computed} computed, {res.errors} errors")
    push_paths = write_push_summary(out / PUSH_DIR, push_rows)
    push_summary = summarize_push_campaign(push_rows)
    push_summary.pop("_cells", None)

    # 2. gait table
    _say(log, f"[2/4] gait table in {out / GAIT_DIR}")
    gait_rows, gait_configs, gait_md = run_gait_table(
        controllers, out / GAIT_DIR, workers=workers, num_steps=gait_steps, progress=progress,
        retry_errors=retry_errors, command_line=cmd, setup=setup, backend=backend,
        address=address, policy=policy,
    )  # fmt: skip
    _say(log, f"      {len(gait_rows)} runs -> {gait_md}")

    # 3. compute benchmark
    _say(log, "[3/4] compute benchmark (standard gait runs)")
    bench = compute_benchmark(gait_rows, controllers)
    for ctrl, b in bench.items():
        if b["available"]:
            _say(log, f"      {ctrl}: MPC median {_fmt(b['mpc_ms_median'], '.2f')} ms, p95 "
                      f"{_fmt(b['mpc_ms_p95'], '.2f')} ms, real-time factor "
                      f"{_fmt(b['real_time_factor_loop'], '.2f')}")  # fmt: skip
        else:
            _say(log, f"      {ctrl}: {b['note']}")

    # 4. videos
    ref = REFERENCE if REFERENCE in controllers else controllers[0]
    video_entries: list[dict[str, Any]] = []
    if videos:
        _say(log, f"[4/4] videos in {out / VIDEO_DIR}")
        std = next((c for c in gait_configs if c.controller == ref and c.gait == "standard"
                    and c.mpc.tracking == "feasibility" and c.mpc.joint_limits), None)  # fmt: skip
        survived, failed = pick_push_examples(push_rows, ref)
        jobs: list[tuple[str, ScenarioConfig | None, str]] = [
            ("standard-gait", std, f"The standard gait with {ref}."),
        ]

        def push_job(name, row, what, none_note):
            if row is None:
                return (name, None, none_note)
            force, angle = row_push(row)
            return (name, _video_config(row),
                    f"{what}: {force:g} N from {angle:g}° (chosen from the campaign results).")

        jobs.append(push_job("push-survived", survived, "Largest survived push",
                             f"no push survived by {ref} in the campaign"))  # fmt: skip
        jobs.append(push_job("push-failed", failed, "Smallest failed push",
                             f"no push failed for {ref} in the campaign"))  # fmt: skip
        video_entries = make_videos(jobs, out / VIDEO_DIR, log=log)
    else:
        _say(log, "[4/4] videos: skipped (--no-videos)")

    # report.md
    baseline = (
        BASELINE if BASELINE in controllers else next((c for c in controllers if c != ref), None)
    )
    items = paper_comparison(push_summary, gait_rows, reference=ref, baseline=baseline)
    text = _report_markdown(
        out=out, controllers=controllers, quick=quick, cmd=cmd, workers=workers,
        push_configs=push_configs, push_rows=push_rows, push_summary=push_summary,
        push_paths=push_paths, gait_rows=gait_rows, gait_configs=gait_configs, bench=bench,
        items=items, video_entries=video_entries, videos=videos, ref=ref, baseline=baseline,
        elapsed=time.perf_counter() - t_start, setup=setup, backend=backend, address=address,
    )  # fmt: skip
    path = out / REPORT_FILE
    path.write_text(text)
    (out / "report.json").write_text(json.dumps(json_safe({
        "controllers": controllers, "quick": quick, "command_line": cmd, "setup": setup,
        "push_summary": push_summary, "benchmark": bench, "paper_comparison": items,
        "videos": video_entries,
    }), indent=1))  # fmt: skip
    _say(log, f"report: {path}")
    return path


def _backend_note(backend: str, address: str | None) -> str:
    """``""`` for local processes, else where the campaigns ran (for the machine line)."""
    if backend == "process":
        return ""
    return f", campaigns on Ray ({'cluster ' + address if address else 'local instance'})"


def _report_markdown(**k: Any) -> str:
    from jis_gym.evaluation.campaign import _package_version
    from jis_gym.setups import loop_setup

    s = k["push_summary"]
    n_err_push = sum(r.get("status") != "ok" for r in k["push_rows"])
    n_err_gait = sum(r.get("status") != "ok" for r in k["gait_rows"])
    differs = [it for it in k["items"] if it["verdict"] != "agrees"]
    lines = [
        "# JIS-MPC evaluation report",
        "",
        f"- generated {time.strftime('%Y-%m-%d %H:%M:%S %z')} by jis-gym "
        f"{_package_version()}; command: `{' '.join(k['cmd'])}`",
        f"- controllers: {', '.join(k['controllers'])}; push grid: "
        f"{'quick (every 90°, 30–180 N every 30 N)' if k['quick'] else 'paper'}"
        f" — {len(s['directions_deg'])} directions × {len(s['forces_n'])} forces; "
        f"{len(k['push_rows'])} push runs ({n_err_push} raised), {len(k['gait_rows'])} gait "
        f"runs ({n_err_gait} raised)",
        f"- loop setup: `{k['setup']}` ({loop_setup(k['setup']).summary})",
        f"- machine: {os.cpu_count()} cores, workers {k['workers'] or 'all'}"
        f"{_backend_note(k.get('backend', 'process'), k.get('address'))}; this invocation "
        f"took {k['elapsed']:.0f} s (finished runs are reused)",
        "",
        "## Summary against the paper",
        "",
        comparison_markdown(k["items"]),
        "",
    ]
    if differs:
        lines += ["**Where the measured results differ from (or do not test) the paper's "
                  "claims:**", ""]  # fmt: skip
        lines += [f"- {it['experiment']} ({it['verdict'].strip('*')}): {it['measured']}."
                  for it in differs]  # fmt: skip
    else:
        lines += ["Every claim checked here agrees with the measured results."]
    lines += [
        "",
        "## 1. Push recovery (Section VII-C, Fig. 4)",
        "",
        f"Push-recovery gait (0.2 m/s, {k['push_configs'][0].gait_config.num_steps} "
        "steps), a 0.1-s push on the torso at t = 3 s from each direction (0° = front, "
        "90° = left, 180° = rear, 270° = right) and force; one independent run each. "
        "Maximum sustained force: "
        "the largest tested force such that every tested force up to it succeeded "
        "('–' = even the smallest failed, '\\*' = incomplete).",
        "",
        f"![maximum sustained push force]({PUSH_DIR}/{Path(k['push_paths']['radial_png']).name})",
        "",
        push_table_markdown(s) if s["max_force"] else "_no push results_",
        "",
        f"Files: `{PUSH_DIR}/max_force.csv`, `{PUSH_DIR}/success_grid.csv`, "
        f"`{PUSH_DIR}/summary.json`, `{PUSH_DIR}/results.jsonl`.",
        "",
    ]
    cmp = compare_push(s, k["ref"], k["baseline"]) if k["baseline"] else None
    if cmp is not None:
        per = ", ".join(
            f"{a}°: {d:+g}" for a, d in sorted(cmp["diff"].items(), key=lambda kv: float(kv[0]))
        )
        lines += [f"Margin {k['ref']} − {k['baseline']} [N] per direction: {per}.", ""]
    gait = gait_table_markdown(k["gait_rows"], k["gait_configs"], image_prefix=f"{GAIT_DIR}/",
                               heading_level=2)  # fmt: skip
    gait = gait.replace("## Gait experiments", "## 2. Gait experiments", 1)
    gait = gait.replace("### Plots", "### Gait plots", 1)
    lines += [gait, ""]
    lines += [
        "## 3. Compute benchmark",
        "",
        "Controller iteration (QP preparation + solve) on the standard-gait run of the gait "
        "table, from the run's own per-tick timings; tick = controller + simulator step. "
        "Real-time factor: simulated time over the loop's wall time (> 1 is faster than real "
        "time; 'incl. setup' also counts model loading and metric computation). The control "
        f"period is {CONTROL_PERIOD_MS:g} ms. Runs shared the machine with other workers, so "
        "these are upper bounds on an idle machine's times.",
        "",
        benchmark_markdown(k["bench"]),
        "",
        "## 4. Videos",
        "",
    ]
    if k["videos"]:
        lines += [videos_markdown(k["video_entries"]) or "_none_", ""]
    else:
        lines += ["Videos were not rendered (`--no-videos`).", ""]
    return "\n".join(lines)
