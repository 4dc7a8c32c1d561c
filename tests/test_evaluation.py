"""Evaluation machinery: scenario configs, metrics, campaigns, summaries, plots, CLI."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from jis_gym.evaluation import (
    ControllerOutput,
    ScenarioConfig,
    ScenarioLog,
    arm_swing,
    compute_metrics,
    register_controller,
    run_scenario,
    unregister_controller,
)
from jis_gym.evaluation.campaign import (
    load_results,
    max_sustained_force,
    push_campaign_configs,
    run_campaign,
    summarize_push_campaign,
    write_push_summary,
)
from jis_gym.evaluation.metrics import convex_hull, point_in_convex_polygon
from jis_gym.robot import description as desc


class HoldController:
    """Holds the initial joint angles: stands still (a fast stand-in for a walker)."""

    name = "test-hold"

    def __init__(self, **_: object) -> None:
        self.q = None

    def reset(self, measurement, plan) -> None:
        self.q = measurement.q[7:].copy()

    def step(self, measurement) -> ControllerOutput:
        return ControllerOutput(q_ref=self.q, qdot_ref=np.zeros_like(self.q), ok=True,
                                status="n/a", compute_time_s=1e-4)  # fmt: skip


@pytest.fixture(autouse=True)
def hold_controller():
    register_controller("test-hold", HoldController, replace=True)
    yield
    unregister_controller("test-hold")


# ----------------------------------------------------------------------------- config
@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"gait": "moonwalk"}, "gait"),
        ({"num_steps": 0}, "num_steps"),
        ({"controller": "lqr"}, "controller"),
        ({"tracking": "com"}, "tracking"),
        ({"push_force_n": -5.0}, "push_force_n"),
        ({"push_duration_s": 0.0}, "push_duration_s"),
        ({"push_angle_deg": math.nan}, "push_angle_deg"),
        ({"max_duration_s": -1.0}, "max_duration_s"),
        ({"joint_limits": "yes"}, "joint_limits"),
        ({"velocity_mps": 3.0}, "velocity_mps"),
        ({"setup": "dart"}, "setup"),
        ({"swing_time_law": "cubic"}, "swing_time_law"),
        ({"touchdown": "on"}, "touchdown"),
        ({"contact_sampling": "both"}, "contact_sampling"),
        ({"relanding_tilt_rad": 0.5}, "relanding_tilt_rad"),
        ({"friction": 5.0}, "friction"),
        ({"friction": "high"}, "friction"),
        ({"contact_time_constant_s": 0.0005}, "contact_time_constant_s"),
        ({"contact": "hard"}, "contact"),
        ({"contact": "rigid"}, "contact"),  # the servo setup's position actuation
        ({"setup": "paper", "physics_dt_s": 0.01}, "physics_dt_s"),
        ({"setup": "paper", "physics_dt_s": "fast"}, "physics_dt_s"),
    ],
)
def test_scenario_config_rejects_bad_input(kwargs, field) -> None:
    with pytest.raises(ValueError, match=field):
        ScenarioConfig(**kwargs)


def test_unknown_controller_lists_valid_names() -> None:
    from jis_gym.evaluation import make_controller

    with pytest.raises(ValueError, match="'jis'"):
        make_controller("lqr")


def test_scenario_config_key_and_roundtrip() -> None:
    a = ScenarioConfig(gait="push-recovery", push_force_n=30, push_angle_deg=90)
    b = ScenarioConfig(gait="push-recovery", push_force_n=30.0, push_angle_deg=90.0, name="x")
    c = ScenarioConfig(gait="push-recovery", push_force_n=40.0, push_angle_deg=90.0)
    assert a.key() == b.key() != c.key()
    assert ScenarioConfig.from_dict(a.to_dict()) == a
    assert a.push().magnitude_n == 30.0 and ScenarioConfig().push() is None
    assert a.mpc_config().tracking == "feasibility"
    assert ScenarioConfig(tracking="zmp", joint_limits=False).mpc_config().joint_limits is False
    paper = ScenarioConfig(setup="paper").mpc_config()
    assert paper.feedback == "measured" and paper.double_support_contact == "support"
    assert paper.touchdown_constraint and not ScenarioConfig().mpc_config().touchdown_constraint
    assert ScenarioConfig().mpc_config().feedback == "internal"
    assert ScenarioConfig(setup="paper").key() != ScenarioConfig().key()
    # The paper setup's touch-down rows (on since they were added) are in its key.
    paper_key = ScenarioConfig(setup="paper").key()
    assert paper_key == ScenarioConfig(setup="paper", touchdown=True).key()
    assert paper_key != ScenarioConfig(setup="paper", touchdown=False).key()
    # Overrides of the gait's swing time law and of the setup's touch-down rows.
    q = ScenarioConfig(gait="short-step", swing_time_law="quintic", touchdown=False, setup="paper")
    assert q.gait_config().swing_time_law == "quintic"
    assert q.mpc_config().touchdown_constraint is False
    assert ScenarioConfig(touchdown=True).mpc_config().touchdown_constraint is True
    assert q.key() != ScenarioConfig(gait="short-step", setup="paper").key()
    assert "quintic-swing" in q.label and "touchdown-off" in q.label
    sampled = ScenarioConfig(contact_sampling="sample")
    assert sampled.mpc_config().contact_sampling == "sample"
    assert sampled.key() != ScenarioConfig().key() and "contact-sample" in sampled.label
    with pytest.raises(ValueError, match="contact_sampling"):
        ScenarioConfig(contact_sampling="both")
    # The paper setup samples (17) as written and lands tilted soles again; servo does not.
    assert paper.contact_sampling == "sample" and paper.relanding_tilt_rad == pytest.approx(0.007)
    servo = ScenarioConfig().mpc_config()
    assert servo.contact_sampling == "interval" and servo.relanding_tilt_rad == 0.0
    held = ScenarioConfig(setup="paper", contact_sampling="interval", relanding_tilt_rad=0.0)
    assert held.mpc_config().contact_sampling == "interval"
    assert held.mpc_config().relanding_tilt_rad == 0.0
    assert held.key() != paper_key and "reland0rad" in held.label
    assert ScenarioConfig(setup="paper", contact_sampling="sample").key() == paper_key
    # The ZMP height model: constant z_c (eq. 10) keeps the old keys; eq. (6) is a new run.
    assert paper.zmp_height == "constant"
    assert ScenarioConfig(setup="paper", zmp_height="constant").key() == paper_key
    aux = ScenarioConfig(setup="paper", zmp_height="auxiliary")
    assert aux.mpc_config().zmp_height == "auxiliary"
    assert aux.key() != paper_key and "zmp-height-auxiliary" in aux.label
    with pytest.raises(ValueError, match="zmp_height"):
        ScenarioConfig(zmp_height="measured")


#: Three runs of the push campaign of 2026-12-14 (left foot first, before ``setup`` existed)
#: and their keys.
_OLD_RUNS = [
    (0.0, 30.0, "03a10753dec6075f"),
    (180.0, 70.0, "5cbcd05cdb94ca4a"),
    (330.0, 180.0, "0988a390faa30478"),
]


def test_scenario_keys_follow_the_plan(monkeypatch: pytest.MonkeyPatch) -> None:
    """Settings added since (setup) leave the identity of older runs alone, so their results
    files still resume; a changed plan does not: the push gait now swings the right foot
    first and stops with a half step, and the runs written with the earlier plan no longer
    match."""
    from jis_gym.gait import config as gait_config

    for angle, force, key in _OLD_RUNS:
        old = {
            "gait": "push-recovery", "num_steps": 8, "velocity_mps": 0.2, "controller": "jis",
            "tracking": "feasibility", "joint_limits": True, "push_force_n": force,
            "push_angle_deg": angle, "push_time_s": 3.0, "push_duration_s": 0.1,
            "max_duration_s": None, "settle_after_s": 1.0, "name": "",
        }  # fmt: skip
        now = ScenarioConfig.from_dict(old).key()
        assert now != key
        assert ScenarioConfig.from_dict(old | {"setup": "servo"}).key() == now
        defaults = {"swing_time_law": None, "touchdown": None, "contact_sampling": None,
                    "relanding_tilt_rad": None}  # fmt: skip
        assert ScenarioConfig.from_dict(old | defaults).key() == now
        assert ScenarioConfig.from_dict(old | {"setup": "paper"}).key() != now
        with monkeypatch.context() as m:  # the plan of those runs: their key again
            m.setitem(gait_config.GAIT_PRESETS, "push-recovery",
                      gait_config.GaitConfig(velocity_mps=0.2, stop_step_fraction=1.0))  # fmt: skip
            assert ScenarioConfig.from_dict(old).key() == key
        assert ScenarioConfig.from_dict(old | {"contact_sampling": "interval"}).key() == now
        assert ScenarioConfig.from_dict(old | {"relanding_tilt_rad": 0.0}).key() == now


# ----------------------------------------------------------------------------- metrics
def test_convex_hull_and_inclusion() -> None:
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], dtype=float)
    hull = convex_hull(square)
    assert len(hull) == 4
    assert point_in_convex_polygon([0.5, 0.2], hull)
    assert point_in_convex_polygon([1.0, 0.5], hull)  # on the edge
    assert not point_in_convex_polygon([1.1, 0.5], hull)
    assert not point_in_convex_polygon([np.nan, 0.5], hull)


def _synthetic_log(n: int = 200, opposition: bool = True, inside_every: int = 4) -> ScenarioLog:
    t = 0.01 * np.arange(1, n + 1)
    rows = []
    for k, tk in enumerate(t):
        joints = np.zeros(desc.N_JOINTS)
        phase = 2 * math.pi * tk / 2.0  # 2-s stride
        for side, sign in (("L", 1.0), ("R", -1.0)):
            hip = sign * 0.3 * math.sin(phase)
            joints[desc.joint_index(f"{side}_HIP_P")] = -0.4 + hip
            joints[desc.joint_index(f"{side}_SHOULDER_P")] = (-hip if opposition else hip) * 0.5
        contact = np.array([True, k % 10 != 0])
        rows.append({
            "time": tk, "com": np.array([0.3 * tk, 0.0, 0.76]), "zmp": np.zeros(2),
            "contact": contact if k % 50 else np.array([False, False]),
            "zmp_inside": (k % inside_every != 0) and bool(k % 50),
            "sole_positions": np.zeros((2, 3)), "joints": joints, "torso_pitch": 0.01,
            "torso_tilt": 0.02, "qp_ok": k != 7, "qp_status": "solved", "mpc_time": 0.01,
            "tick_time": 0.012, "push_force": np.zeros(3),
        })  # fmt: skip
    return ScenarioLog.from_rows(rows)


def test_metrics_on_synthetic_log() -> None:
    log = _synthetic_log()
    lower, upper = np.full(desc.N_JOINTS, -0.5), np.full(desc.N_JOINTS, 0.5)
    m = compute_metrics(log, scenario="synthetic", footsteps=[], fell_at_s=None,
                        fall_reason=None, joint_lower=lower, joint_upper=upper)  # fmt: skip
    # 4 of 200 ticks have no contact; of the other 196, every 4th (k % 4 == 0) is outside.
    with_contact = [k for k in range(200) if k % 50]
    expected = np.mean([k % 4 != 0 for k in with_contact])
    assert m["zmp_inside_fraction"] == pytest.approx(expected)
    assert m["contact_ticks"] == 196
    assert m["success"] and m["fell_at_s"] is None
    assert m["qp_failures"] == 1
    assert m["distance_m"] == pytest.approx(0.3 * 1.99)
    assert m["max_joint_limit_violation_rad"] == pytest.approx(0.2, abs=1e-3)  # hip -0.7
    assert m["mpc_ms_median"] == pytest.approx(10.0)
    assert m["torso_pitch_max_deg"] == pytest.approx(math.degrees(0.01))
    assert m["arm_swing_phase"] == "in opposition" and m["arm_hip_correlation"] < -0.99
    assert m["arm_swing_amplitude_deg"] == pytest.approx(math.degrees(0.15), rel=0.02)


def test_arm_swing_phase_sign() -> None:
    assert arm_swing(_synthetic_log(opposition=False).joints)["arm_swing_phase"] == "in phase"
    still = np.zeros((100, desc.N_JOINTS))
    assert arm_swing(still)["arm_swing_phase"] == "no swing"


# ----------------------------------------------------------------------------- runs
def test_run_scenario_with_a_registered_controller(tmp_path) -> None:
    res = run_scenario(ScenarioConfig(controller="test-hold", num_steps=2, max_duration_s=0.3))
    m = res.metrics
    assert m["ticks"] == 30 and m["success"] and not m["completed_plan"]
    assert m["zmp_inside_fraction"] == 1.0 and m["steps_completed"] == 0
    assert len(res.footsteps) == 4 and res.log.joints.shape == (30, desc.N_JOINTS)
    from jis_gym.evaluation.plots import plot_scenario

    assert plot_scenario(res, tmp_path / "p.png").stat().st_size > 0
    data = json.loads(res.save_json(tmp_path / "r.json").read_text())
    assert data["metrics"]["ticks"] == 30 and len(data["log"]["time"]) == 30
    # An airborne tick has no ZMP (NaN) and a controller may time nothing: the file stays
    # strict JSON, with null there.
    res.log.zmp[5] = np.nan
    res.metrics["mpc_ms_p95"] = math.inf
    data = _strict_json(res.save_json(tmp_path / "r.json").read_text())
    assert data["log"]["zmp"][5] == [None, None] and data["metrics"]["mpc_ms_p95"] is None
    assert data["log"]["zmp"][4] == pytest.approx(res.log.zmp[4].tolist())


def _strict_json(text: str):
    """``json.loads`` that refuses the NaN / Infinity tokens strict JSON readers reject."""

    def refuse(token: str):
        raise ValueError(f"non-standard JSON token {token}")

    return json.loads(text, parse_constant=refuse)


def test_floor_contact_overrides_reach_the_simulated_world() -> None:
    """``friction`` and ``contact_time_constant_s`` change the setup's world (and only then
    the run's key and label); the servo setup's hold controller stands on the softer floor
    deeper, as MuJoCo's pyramidal cones soften the normal contact with friction."""
    base = ScenarioConfig(controller="test-hold", num_steps=2, max_duration_s=0.3)
    assert base.world_config().friction == 1.0
    slippery = ScenarioConfig(controller="test-hold", num_steps=2, max_duration_s=0.3,
                              friction=0.6, contact_time_constant_s=0.012)  # fmt: skip
    world = slippery.world_config()
    assert world.friction == 0.6 and world.contact_solref == (0.012, 1.0)
    assert slippery.key() != base.key() and "friction0.6" in slippery.label
    assert ScenarioConfig(friction=None).key() == ScenarioConfig().key()
    sole_z = [float(np.mean(run_scenario(c).log.sole_positions[-10:, :, 2])) for c in (
        ScenarioConfig(controller="test-hold", num_steps=2, max_duration_s=0.3, friction=mu)
        for mu in (0.6, 1.2))]  # fmt: skip
    assert sole_z[1] < sole_z[0]


def test_real_jis_mpc_closed_loop_half_second() -> None:
    """The real controller in the loop for 0.5 s of the standard gait (initial double support)."""
    res = run_scenario(ScenarioConfig(gait="standard", num_steps=2, max_duration_s=0.5))
    m = res.metrics
    assert m["ticks"] == 50, m
    assert m["success"], m  # no fall while both feet are down
    assert m["qp_failures"] == 0
    assert m["mpc_ms_median"] is not None and m["mpc_ms_median"] > 0
    assert m["zmp_inside_fraction"] is not None and m["zmp_inside_fraction"] > 0.9
    assert set(res.log.qp_status) <= {"solved"}


def test_fall_is_reported() -> None:
    """A push far beyond what standing can take ends the run as a fall."""
    cfg = ScenarioConfig(controller="test-hold", num_steps=2, push_force_n=1500.0,
                         push_time_s=0.05, push_duration_s=0.2, max_duration_s=3.0)  # fmt: skip
    m = run_scenario(cfg).metrics
    assert not m["success"] and m["fell_at_s"] is not None and m["fell_at_s"] < 3.0
    assert m["fall_reason"]


# ----------------------------------------------------------------------------- campaigns
CALLS: list[str] = []


def fake_run(config: ScenarioConfig) -> dict:
    CALLS.append(config.key())
    if config.push_force_n == 60.0:
        raise RuntimeError("solver exploded")
    return {"scenario": config.label, "success": config.push_force_n < 50.0, "fell_at_s": None}


def interrupting_run(config: ScenarioConfig) -> dict:
    if len(CALLS) == 2:
        raise KeyboardInterrupt
    return fake_run(config)


def _four_configs():
    return push_campaign_configs(["test-hold"], directions_deg=[0.0],
                                 forces_n=[30.0, 40.0, 50.0, 60.0])  # fmt: skip


def test_campaign_writes_resumes_and_records_errors(tmp_path) -> None:
    CALLS.clear()
    configs = _four_configs()
    with pytest.raises(KeyboardInterrupt):
        run_campaign(configs, tmp_path, workers=1, run_fn=interrupting_run, progress=False)
    rows = load_results(tmp_path)
    assert len(rows) == 2 and all(r["status"] == "ok" for r in rows)
    done = {r["key"] for r in rows}

    CALLS.clear()
    res = run_campaign(configs, tmp_path, workers=1, run_fn=fake_run, progress=False,
                       command_line=["jis-eval", "test"])  # fmt: skip
    assert res.skipped == 2 and res.computed == 2 and res.errors == 1
    assert not done & set(CALLS) and len(CALLS) == 2  # finished runs were not redone
    rows = load_results(tmp_path)
    assert len(rows) == 4 and len({r["key"] for r in rows}) == 4
    err = [r for r in rows if r["status"] == "error"]
    assert len(err) == 1 and "solver exploded" in err[0]["error"]
    assert err[0]["config"]["push_force_n"] == 60.0
    meta = json.loads((tmp_path / "campaign.json").read_text())
    assert meta["command_line"] == ["jis-eval", "test"] and meta["version"]
    assert len(meta["configs"]) == 4

    CALLS.clear()  # a third run does nothing; retry_errors reruns only the crashed one
    again = run_campaign(configs, tmp_path, workers=1, run_fn=fake_run, progress=False)
    assert again.computed == 0
    res = run_campaign(configs, tmp_path, workers=1, run_fn=fake_run, progress=False,
                       retry_errors=True)  # fmt: skip
    assert res.computed == 1 and len(CALLS) == 1


def test_campaign_in_worker_processes(tmp_path) -> None:
    res = run_campaign(_four_configs(), tmp_path, workers=2, run_fn=fake_run, progress=True)
    assert res.computed == 4 and res.errors == 1
    rows = load_results(tmp_path / "results.jsonl")
    assert len(rows) == 4
    assert {r["pid"] for r in rows if "pid" in r} - {__import__("os").getpid()}  # other processes


# ----------------------------------------------------------------------------- summary
def test_max_sustained_force() -> None:
    forces = [30.0, 40.0, 50.0, 60.0]
    assert max_sustained_force(forces, [True, True, False, True]) == 40.0
    assert max_sustained_force(forces, [True, True, True, True]) == 60.0
    assert max_sustained_force(forces, [False, True, True, True]) is None
    assert max_sustained_force(forces[::-1], [True, False, True, True]) == 40.0  # unsorted
    assert max_sustained_force(forces, [True, None, True, True]) == 30.0  # missing = not ok


def _row(ctrl, angle, force, ok, status="ok"):
    cfg = ScenarioConfig(gait="push-recovery", controller=ctrl, push_angle_deg=angle,
                         push_force_n=force)  # fmt: skip
    return {"key": cfg.key(), "config": cfg.to_dict(), "status": status,
            "metrics": {"success": ok}}  # fmt: skip


def test_push_summary_and_radial_plot(tmp_path) -> None:
    rows = []
    outcomes = {0: [1, 1, 0, 1], 90: [1, 1, 1, 1], 180: [0, 1, 1, 1], 270: [1, 1, 1, 0]}
    for ctrl, shift in (("jis", 0), ("test-hold", 1)):
        for angle, oks in outcomes.items():
            for f, ok in zip((30, 40, 50, 60), oks[shift:] + oks[:shift], strict=True):
                rows.append(_row(ctrl, angle, f, bool(ok)))
    rows.append(_row("jis", 90, 70, False, status="error"))  # a crashed run is a failure
    with (tmp_path / "results.jsonl").open("w") as fh:
        fh.writelines(json.dumps(r) + "\n" for r in rows)
    s = summarize_push_campaign(load_results(tmp_path))
    assert s["max_force"]["jis"] == {"0": 40.0, "90": 60.0, "180": None, "270": 50.0}
    # 70 N was run only for jis at 90 deg: every other cell misses a force.
    assert s["incomplete"] == {"jis": ["0", "180", "270"], "test-hold": ["0", "90", "180", "270"]}
    paths = write_push_summary(tmp_path)
    assert paths["radial_png"].stat().st_size > 1000
    text = paths["max_force_csv"].read_text()
    assert "jis,0,40" in text and "jis,180,," in text
    assert "largest tested force" in json.loads(paths["summary_json"].read_text())["definition"]
    assert len(paths["grid_csv"].read_text().splitlines()) == 1 + len(rows)


# ----------------------------------------------------------------------------- CLI
def test_cli_gait(tmp_path, capsys) -> None:
    from jis_gym.cli import eval_main

    argv = ["gait", "standard", "--controller", "test-hold", "--steps", "2",
            "--max-duration", "0.2", "--json", str(tmp_path / "r.json"),
            "--plot", str(tmp_path / "p.png")]  # fmt: skip
    assert eval_main(argv) == 0
    out = capsys.readouterr().out
    assert "SUCCESS" in out and "ZMP in support" in out and "arm swing" in out
    assert (tmp_path / "p.png").exists() and (tmp_path / "r.json").exists()
    run = _strict_json((tmp_path / "r.json").read_text())
    m = run["metrics"]
    issue_keys = (
        "scenario", "success", "fell_at_s", "distance_m", "mean_speed_mps", "steps_completed",
        "zmp_inside_fraction", "max_joint_limit_violation_rad", "qp_failures", "mpc_ms_median",
        "mpc_ms_p95", "torso_pitch_max_deg", "arm_swing_amplitude_deg",
    )  # fmt: skip
    assert set(issue_keys) <= set(m)
    assert m["success"] is True and m["fell_at_s"] is None and m["scenario"].startswith("standard")
    assert ScenarioConfig.from_dict(run["config"]).key() == run["key"]
    assert len(run["log"]["time"]) == 20 and len(run["footsteps"]) >= 2
    fall = ["gait", "standard", "--controller", "test-hold", "--steps", "2", "--push-force",
            "1500", "--push-time", "0.05", "--push-duration", "0.2",
            "--max-duration", "3"]  # fmt: skip
    assert eval_main(fall) == 1
    assert "FELL" in capsys.readouterr().out
    floor = ["gait", "standard", "--controller", "test-hold", "--steps", "2", "--max-duration",
             "0.1", "--friction", "0.8", "--contact-time-constant", "0.02"]  # fmt: skip
    assert eval_main(floor) == 0
    assert "friction 0.8, contact time constant 20 ms" in capsys.readouterr().out
    assert eval_main(floor[:-2] + ["--contact-time-constant", "0.001"]) == 2
    assert "contact_time_constant_s" in capsys.readouterr().err


def test_cli_push_campaign(tmp_path, capsys) -> None:
    from jis_gym.cli import eval_main

    assert eval_main(["push-campaign", "--controller", "lqr", "--out", str(tmp_path)]) == 2
    assert "valid names" in capsys.readouterr().err
    argv = ["push-campaign", "--controller", "test-hold", "--workers", "2", "--out",
            str(tmp_path), "--directions", "0", "180", "--forces", "30", "--steps", "1",
            "--push-time", "0.2", "--no-progress"]  # fmt: skip
    assert eval_main(argv) == 0
    out = capsys.readouterr().out
    assert "2 runs" in out and "maximum sustained push force" in out
    assert len(load_results(tmp_path)) == 2 and (tmp_path / "push_radial.png").exists()
    assert eval_main(argv) == 0  # resumed: nothing to do
    assert "2 already done, 0 computed" in capsys.readouterr().out


def test_push_on_model_rejects_bad_input() -> None:
    from jis_gym.evaluation.scenario import push_on_model

    pushed = ScenarioConfig(gait="push-recovery", num_steps=4, setup="paper", push_force_n=50.0)
    with pytest.raises(ValueError, match="start must be one of"):
        push_on_model(pushed, "dart")
    with pytest.raises(ValueError, match="push_force_n must be > 0"):
        push_on_model(dataclasses.replace(pushed, push_force_n=0.0))
    with pytest.raises(ValueError, match="controller must be 'jis'"):
        push_on_model(dataclasses.replace(pushed, controller="ismpc"))
    with pytest.raises(ValueError, match="push_time_s must be within the plan"):
        push_on_model(dataclasses.replace(pushed, push_time_s=60.0))
