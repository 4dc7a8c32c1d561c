"""``jis-eval gait-table`` and ``jis-eval report`` on fake runs (no simulation, fast)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from jis_gym.evaluation import (
    ControllerOutput,
    ScenarioConfig,
    ScenarioLog,
    ScenarioResult,
    compute_metrics,
    register_controller,
    unregister_controller,
)
from jis_gym.evaluation import scenario as scenario_mod
from jis_gym.evaluation.campaign import load_results
from jis_gym.evaluation.gait_table import GAITS, gait_table_configs, run_gait_table
from jis_gym.evaluation.report import (
    QUICK_PUSH_DIRECTIONS_DEG,
    QUICK_PUSH_FORCES_N,
    compare_push,
    pick_push_examples,
    run_report,
)
from jis_gym.gait.config import gait_preset
from jis_gym.robot import description as desc
from jis_gym.sim.simulator import Push


class FakeController:
    """Registered so that ScenarioConfig accepts the name; the fake runs never build it."""

    name = "test-fake"

    def __init__(self, **_: object) -> None:
        pass

    def reset(self, measurement, plan) -> None:
        self.q = measurement.q[7:].copy()

    def step(self, measurement) -> ControllerOutput:
        return ControllerOutput(q_ref=self.q, qdot_ref=np.zeros_like(self.q))


@pytest.fixture(autouse=True)
def fake_controller():
    register_controller("test-fake", FakeController, replace=True)
    yield
    unregister_controller("test-fake")


#: push force each fake controller survives (everything up to it); None: survives all
LIMITS = {"jis": 120.0, "test-fake": 60.0}
CALLS: list[dict] = []


def _fake_result(config: ScenarioConfig, success: bool) -> ScenarioResult:
    n = 60
    rows = []
    for k in range(n):
        t = 0.01 * (k + 1)
        joints = np.zeros(desc.N_JOINTS)
        for side, sign in (("L", 1.0), ("R", -1.0)):
            hip = sign * 0.3 * math.sin(2 * math.pi * t)
            joints[desc.joint_index(f"{side}_HIP_P")] = hip
            joints[desc.joint_index(f"{side}_SHOULDER_P")] = -0.5 * hip
        tilt_back = config.mpc.tracking == "zmp"
        rows.append({
            "time": t, "com": np.array([0.3 * t, 0.0, 0.8]), "zmp": np.array([0.3 * t, 0.0]),
            "contact": np.array([True, True]), "zmp_inside": True,
            "sole_positions": np.zeros((2, 3)), "joints": joints,
            "torso_pitch": -0.1 if tilt_back else 0.01, "torso_tilt": 0.02, "qp_ok": True,
            "qp_status": "solved", "mpc_time": 0.004 if config.controller == "jis" else 0.001,
            "tick_time": 0.005, "push_force": np.zeros(3),
        })  # fmt: skip
    log = ScenarioLog.from_rows(rows)
    footsteps = [{"index": j, "foot": "left" if j % 2 else "right",
                  "position": [0.1 * j, 0.1 if j % 2 else -0.1, 0.0], "yaw": 0.0,
                  "t_start": 0.2 * j, "t_land": 0.2 * j + 0.1} for j in range(4)]  # fmt: skip
    fell = None if success else 0.5
    m = compute_metrics(
        log, scenario=config.label, footsteps=footsteps, fell_at_s=fell,
        fall_reason=None if success else "torso tilt above 45 deg",
        joint_lower=np.full(desc.N_JOINTS, -3.0), joint_upper=np.full(desc.N_JOINTS, 3.0),
    )  # fmt: skip
    m["wall_time_s"] = 0.2
    m["steps_completed"] = m["steps_planned"] if success else 0  # the fake log has no swings
    return ScenarioResult(config=config, metrics=m, log=log, footsteps=footsteps)


def fake_run_scenario(config: ScenarioConfig, *, video_path=None, **_: object) -> ScenarioResult:
    CALLS.append({"key": config.key(), "video": video_path})
    if config.gait == "short-step" and config.controller == "test-fake":
        raise RuntimeError("QP blew up")  # a crash row
    limit = LIMITS.get(config.controller)
    success = config.mpc.joint_limits
    push = config.push
    if push is not None and push.magnitude_n > 0:
        success = limit is None or push.magnitude_n <= limit
        if config.controller == "jis" and 180 <= push.angle_deg <= 270:
            success = success or push.magnitude_n <= 150.0
    if video_path is not None:
        from pathlib import Path

        Path(video_path).write_bytes(b"\x00fake mp4")
    return _fake_result(config, success)


@pytest.fixture()
def fake_runs(monkeypatch):
    CALLS.clear()
    monkeypatch.setattr(scenario_mod, "run_scenario", fake_run_scenario)
    yield CALLS


#: The gait table of ``jis`` and ``test-fake``: (controller, gait, tracking, joint limits).
GAIT_TABLE = [
    ("jis", "standard", "feasibility", True), ("jis", "long-step", "feasibility", True),
    ("jis", "short-step", "feasibility", True), ("jis", "long-step", "feasibility", False),
    ("jis", "short-step", "zmp", True), ("test-fake", "standard", "feasibility", True),
    ("test-fake", "long-step", "feasibility", True),
    ("test-fake", "short-step", "feasibility", True),
]  # fmt: skip


def _runs(configs) -> list[tuple[str, str, str, bool]]:
    return [(c.controller, c.gait, c.mpc.tracking, c.mpc.joint_limits) for c in configs]


def test_gait_table_configs() -> None:
    configs = gait_table_configs(["jis", "test-fake"], num_steps=2)
    assert sorted(_runs(configs)) == sorted(GAIT_TABLE)
    assert all(c.gait_config.num_steps == 2 for c in configs)
    # In the paper setup unless told otherwise; the ablations change the MPC alone.
    assert all(c.setup == "paper" and c.mpc.feedback == "measured" for c in configs)
    ablations = {c.name: c.changes() for c in configs if c.mpc != c.reference_mpc()}
    assert ablations == {
        "jis: long-step, no joint limits": {"gait_config.num_steps": 2, "mpc.joint_limits": False},
        "jis: short-step, ZMP-centre tracking": {"gait_config.num_steps": 2, "mpc.tracking": "zmp"},
    }  # fmt: skip
    assert len({c.key() for c in configs}) == len(configs)
    servo = gait_table_configs(["jis"], setup="servo")
    assert len(servo) == 5 and all(c.setup == "servo" for c in servo)
    assert all(c.mpc.feedback == "internal" for c in servo)
    assert [c.gait_config for c in servo[:3]] == [gait_preset(g) for g in GAITS]


def test_gait_table_lists_the_ablations_after_their_controller() -> None:
    assert _runs(gait_table_configs(["jis", "test-fake"], num_steps=2)) == GAIT_TABLE


def test_gait_table_configs_take_any_iterable() -> None:
    configs = gait_table_configs(iter(["jis", "test-fake"]), num_steps=2)
    assert sorted(_runs(configs)) == sorted(GAIT_TABLE)


def test_gait_table_cli_writes_table_plots_and_resumes(tmp_path, fake_runs, capsys) -> None:
    from jis_gym.cli import eval_main

    argv = ["gait-table", "--controller", "jis", "test-fake", "--workers", "1", "--out",
            str(tmp_path), "--steps", "2", "--no-progress"]  # fmt: skip
    assert eval_main(argv) == 0
    assert len(fake_runs) == 8
    text = (tmp_path / "gait_table.md").read_text()
    assert "# Gait experiments" in text and "| controller | scenario | success |" in text
    for label in ("long-step, no joint limits", "short-step, ZMP-centre tracking"):
        assert label in text
    assert "**error**: RuntimeError: QP blew up" in text  # the crash row is in the table
    assert "in opposition" in text
    rows = load_results(tmp_path)
    assert len(rows) == 8 and sum(r["status"] == "error" for r in rows) == 1
    plots = sorted((tmp_path / "plots").glob("*.png"))
    assert len(plots) == 7 and all(p.stat().st_size > 1000 for p in plots)
    assert "](plots/" in text
    fake_runs.clear()
    assert eval_main(argv) == 0  # resumed: nothing is run again
    assert fake_runs == []
    assert eval_main(["gait-table", "--controller", "lqr", "--out", str(tmp_path)]) == 2


def test_report_end_to_end(tmp_path, fake_runs, capsys) -> None:
    from jis_gym.cli import eval_main

    argv = ["report", "--out", str(tmp_path), "--quick", "--workers", "1", "--controller",
            "jis", "test-fake", "--steps", "2", "--push-steps", "2", "--no-progress"]  # fmt: skip
    assert eval_main(argv) == 0
    out = capsys.readouterr().out
    assert "[1/4] push campaign: 48 runs" in out and "report:" in out
    push_rows = load_results(tmp_path / "push-campaign")
    assert len(push_rows) == 2 * len(QUICK_PUSH_DIRECTIONS_DEG) * len(QUICK_PUSH_FORCES_N)
    assert (tmp_path / "push-campaign" / "push_radial.png").exists()
    assert (tmp_path / "gait-table" / "gait_table.md").exists()
    report = (tmp_path / "report.md").read_text()
    for section in ("# JIS-MPC evaluation report", "## Summary against the paper",
                    "## 1. Push recovery", "## 2. Gait experiments", "### Gait plots",
                    "## 3. Compute benchmark", "## 4. Videos"):  # fmt: skip
        assert section in report, section
    assert "](push-campaign/push_radial.png)" in report
    assert "](gait-table/plots/" in report
    # the fake jis survives more in every direction, most in the 3rd quadrant: agreement
    assert "jis larger in 4/4 directions" in report
    assert "baseline here is 'test-fake', not IS-MPC" in report
    # the fake runs reproduce every claim: the ablations fail / tilt back, arms in opposition
    assert "Every claim checked here agrees" in report
    assert "| jis | 4.00 | 4.00 |" in report  # MPC median/p95 from the fake 4-ms iterations
    videos = json.loads((tmp_path / "videos" / "videos.json").read_text())
    assert set(videos) == {"standard-gait", "push-survived", "push-failed"}
    assert videos["push-survived"]["config"]["push"]["magnitude_n"] == 150.0  # largest survived
    assert videos["push-failed"]["config"]["push"]["magnitude_n"] == 150.0  # smallest failed
    assert "videos/push-failed.mp4" in report
    n_before = len(fake_runs)
    assert eval_main(argv) == 0  # everything resumed, videos reused
    assert len(fake_runs) == n_before
    assert "reused" in capsys.readouterr().out


def test_report_without_failed_or_survived_push(tmp_path, fake_runs, monkeypatch) -> None:
    monkeypatch.setitem(LIMITS, "jis", None)  # jis survives every push: no failed one
    path = run_report(tmp_path / "a", controllers=["jis"], workers=1, gait_steps=2,
                      push_steps=2, directions=[0.0], forces=[30.0, 40.0], progress=False,
                      log=None)  # fmt: skip
    text = path.read_text()
    assert "**push-failed**: no video — no push failed for jis in the campaign" in text
    assert "videos/push-survived.mp4" in text
    assert "no comparison" in text  # no baseline controller in this report
    assert "not measured" in text

    monkeypatch.setitem(LIMITS, "jis", 10.0)  # every push fails: no survived one
    path = run_report(tmp_path / "b", controllers=["jis"], workers=1, gait_steps=2,
                      push_steps=2, directions=[90.0], forces=[30.0], progress=False,
                      log=None)  # fmt: skip
    text = path.read_text()
    assert "**push-survived**: no video — no push survived by jis in the campaign" in text
    assert "videos/push-failed.mp4" in text


def test_pick_and_compare_helpers() -> None:
    def row(ctrl, a, f, ok, status="ok"):
        c = ScenarioConfig(gait="push-recovery", controller=ctrl,
                           push=Push(angle_deg=a, magnitude_n=f, start_s=3.0))  # fmt: skip
        return {"key": c.key(), "config": c.to_dict(), "status": status,
                "metrics": {"success": ok}}  # fmt: skip

    rows = [row("jis", 0, 30, True), row("jis", 0, 40, False), row("jis", 90, 50, True),
            row("jis", 90, 60, False, status="error")]  # fmt: skip
    s, f = pick_push_examples(rows, "jis")
    assert s["config"]["push"]["magnitude_n"] == 50.0 and f["config"]["push"]["magnitude_n"] == 40.0
    assert pick_push_examples(rows, "ismpc") == (None, None)
    summary = {"max_force": {"jis": {"0": 60.0, "210": 150.0}, "ismpc": {"0": 60.0, "210": None}}}
    cmp = compare_push(summary, "jis", "ismpc")
    assert cmp["diff"] == {"0": 0.0, "210": 150.0} and cmp["equal"] == ["0"]
    assert cmp["best_direction"] == "210" and cmp["third_quadrant_mean"] == 150.0
    assert compare_push(summary, "jis", "policy") is None


def test_report_and_gait_table_functions_run_in_workers(tmp_path, fake_runs) -> None:
    """Two worker processes (forked: they see the patched run_scenario)."""
    rows, configs, md = run_gait_table(["test-fake"], tmp_path, workers=2, num_steps=2,
                                       progress=False)  # fmt: skip
    assert len(rows) == 3 and md.exists()
    assert {r["status"] for r in rows} == {"ok", "error"}
