"""Evaluation machinery: scenario configs, metrics, campaigns, summaries, plots, CLI."""

from __future__ import annotations

import dataclasses
import json
import math
import re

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
    row_push,
    run_campaign,
    summarize_push_campaign,
    write_push_summary,
)
from jis_gym.evaluation.metrics import convex_hull, point_in_convex_polygon
from jis_gym.gait.config import gait_preset
from jis_gym.mpc.adaptation import StepAdaptationConfig
from jis_gym.mpc.config import MPCConfig, MPCWeights
from jis_gym.robot import description as desc
from jis_gym.setups import DEFAULT_SETUP, loop_setup
from jis_gym.sim.simulator import Push


class HoldController:
    """Holds the initial joint angles with the position servos: stands still (a fast
    stand-in for a walker). It commands no joint accelerations, so it runs in the servo
    setup (:data:`HOLD`)."""

    name = "test-hold"

    def __init__(self, **_: object) -> None:
        self.q = None

    def reset(self, measurement, plan) -> None:
        self.q = measurement.q[7:].copy()

    def step(self, measurement) -> ControllerOutput:
        return ControllerOutput(q_ref=self.q, qdot_ref=np.zeros_like(self.q), ok=True,
                                status="n/a", compute_time_s=1e-4)  # fmt: skip


#: The settings of a short run of the hold controller: the servo setup, a 2-step plan.
HOLD = {"controller": "test-hold", "setup": "servo", "gait_config": {"num_steps": 2}}


@pytest.fixture(autouse=True)
def hold_controller():
    register_controller("test-hold", HoldController, replace=True)
    yield
    unregister_controller("test-hold")


# ----------------------------------------------------------------------------- config
def _push(magnitude_n: float = 30.0, angle_deg: float = 0.0, start_s: float = 3.0,
          duration_s: float = 0.1) -> Push:  # fmt: skip
    return Push(angle_deg=angle_deg, magnitude_n=magnitude_n, start_s=start_s,
                duration_s=duration_s)  # fmt: skip


#: A bad setting (as ScenarioConfig fields, JSON-like) and what its message must name.
_BAD_SETTINGS = [
    ({"gait": "moonwalk"}, "gait"),
    ({"gait_config": {"num_steps": 0}}, "gait_config: num_steps"),
    ({"gait_config": {"num_steps": 2.5}}, "gait_config: num_steps"),
    ({"controller": "lqr"}, "controller"),
    ({"mpc": {"tracking": "com"}}, "mpc.tracking"),
    ({"push": {"angle_deg": 0.0, "magnitude_n": -5.0, "start_s": 3.0}}, "magnitude_n"),
    ({"push": {"angle_deg": 0.0, "magnitude_n": 30.0, "start_s": 3.0, "duration_s": 0.0}},
     "duration_s"),
    ({"push": {"angle_deg": math.nan, "magnitude_n": 30.0, "start_s": 3.0}}, "angle_deg"),
    ({"push": {"magnitude_n": 30.0}}, "push"),  # angle and start missing
    ({"max_duration_s": -1.0}, "max_duration_s"),
    ({"settle_after_s": -1.0}, "settle_after_s"),
    ({"mpc": {"joint_limits": "yes"}}, "mpc.joint_limits"),
    ({"gait_config": {"velocity_mps": 3.0}}, "gait_config: velocity_mps"),
    ({"setup": "dart"}, "setup"),
    ({"gait_config": {"swing_time_law": "cubic"}}, "gait_config: swing_time_law"),
    ({"mpc": {"touchdown_constraint": "on"}}, "mpc.touchdown_constraint"),
    ({"mpc": {"contact_sampling": "both"}}, "mpc.contact_sampling"),
    ({"mpc": {"relanding_tilt_rad": 0.5}}, "mpc.relanding_tilt_rad"),
    ({"mpc": {"zmp_height": "measured"}}, "mpc.zmp_height"),
    ({"mpc": {"feedback": "hybrid"}}, "mpc.feedback"),  # removed
    ({"mpc": {"weights": {"feasibility": -1.0}}}, "weights.feasibility"),
    ({"mpc": {"step_adaptation": True}}, "mpc.step_adaptation"),
    ({"mpc": {"step_adaptation": {"trigger_margin": 1.0}}}, "trigger_margin"),
    ({"controller": "ismpc", "mpc": {"step_adaptation": {}}}, "mpc.step_adaptation"),
    ({"mpc": {"com_height": 0.8}}, "mpc.com_height"),  # not the gait's
    ({"mpc": 3}, "mpc must be"),
    ({"world": {"friction": 5.0}}, "world.friction"),
    ({"world": {"friction": "high"}}, "world.friction"),
    ({"world": {"contact_solref": (0.0005, 1.0)}}, "world.contact_solref"),
    ({"world": {"contact": "hard"}}, "world.contact"),
    ({"setup": "servo", "world": {"contact": "rigid"}}, "world.contact"),  # position servos
    ({"world": {"physics_dt_s": 0.01}}, "world.physics_dt_s"),  # 5 ms at most, soft contacts
    ({"world": {"physics_dt_s": "fast"}}, "world.physics_dt_s"),
    ({"fall_tilt_deg": 0.0}, "fall_tilt_deg must be in (0, 180] deg"),
    ({"fall_tilt_deg": 200.0}, "fall_tilt_deg must be in (0, 180] deg"),
    ({"fall_tilt_deg": "flat"}, "fall_tilt_deg must be in (0, 180] deg"),
]  # fmt: skip


@pytest.mark.parametrize(("settings", "field"), _BAD_SETTINGS)
def test_scenario_config_rejects_bad_input(settings, field) -> None:
    """A bad value, at any depth, raises ValueError naming its field: from JSON
    (:meth:`ScenarioConfig.from_dict`) and from the constructor."""
    with pytest.raises(ValueError, match=re.escape(field)):
        ScenarioConfig.from_dict(settings)
    if "push" not in settings:  # the constructor takes a Push, not a mapping
        with pytest.raises(ValueError, match=re.escape(field)):
            ScenarioConfig(**settings)


@pytest.mark.parametrize(
    ("settings", "unknown", "valid"),
    [
        ({"num_steps": 6}, "num_steps", "gait_config"),  # a flat field of the old config
        ({"push_force_n": 30.0}, "push_force_n", "push"),
        ({"gait_config": {"steps": 6}}, "steps", "num_steps"),
        ({"mpc": {"lag_compensation_s": 0.05}}, "lag_compensation_s", "feedback"),  # removed
        ({"mpc": {"servo_lead_s": 0.01}}, "servo_lead_s", "heading_feedback_s"),  # removed
        ({"mpc": {"weights": {"W_f": 1.0}}}, "W_f", "feasibility"),
        ({"mpc": {"step_adaptation": {"margin": 0.5}}}, "margin", "trigger_margin"),
        ({"world": {"contact_time_constant_s": 0.02}}, "contact_time_constant_s",
         "contact_solref"),
    ],
)  # fmt: skip
def test_unknown_fields_are_listed_with_the_valid_ones(settings, unknown, valid) -> None:
    with pytest.raises(ValueError, match="unknown field") as info:
        ScenarioConfig.from_dict(settings)
    assert unknown in str(info.value) and valid in str(info.value)
    if len(settings) == 1 and next(iter(settings)) in {"gait_config", "mpc", "world"}:
        with pytest.raises(ValueError, match=unknown):
            ScenarioConfig(**settings)
    else:
        with pytest.raises(TypeError):  # not a field of the dataclass
            ScenarioConfig(**settings)


def test_unknown_controller_lists_valid_names() -> None:
    from jis_gym.evaluation import make_controller

    with pytest.raises(ValueError, match="'jis'"):
        make_controller("lqr")


def test_scenario_config_defaults_are_the_paper_setup() -> None:
    """``ScenarioConfig()`` is the standard gait in the paper setup: the setup's world and
    its MPC (``MPCConfig()``'s defaults) at the gait's CoM height, nothing changed."""
    config = ScenarioConfig()
    assert config.setup == "paper" == DEFAULT_SETUP and config.push is None
    assert config.gait_config == gait_preset("standard")
    assert config.mpc == MPCConfig() == loop_setup("paper").mpc_config(com_height=0.77)
    assert config.world == loop_setup("paper").world
    assert config.world.actuation == "acceleration" and config.world.physics_dt_s == 0.005
    mpc = config.mpc
    assert mpc.feedback == "measured" and mpc.double_support_contact == "support"
    assert mpc.touchdown_constraint and mpc.contact_sampling == "sample"
    assert mpc.relanding_tilt_rad == pytest.approx(0.007) and mpc.zmp_height == "constant"
    assert mpc.tracking == "feasibility" and mpc.joint_limits and mpc.step_adaptation is None
    assert config.changes() == {} and config.label == "standard/jis/paper"
    # The servo setup: position servos, 1-ms physics, the MPC from its own state, (17) on
    # both soles over the interval, no touch-down rows, no re-landing.
    servo = ScenarioConfig(setup="servo")
    assert servo.world == loop_setup("servo").world and servo.world.actuation == "position"
    assert servo.mpc == loop_setup("servo").mpc_config(com_height=0.77)
    assert servo.mpc.feedback == "internal" and servo.mpc.double_support_contact == "both"
    assert not servo.mpc.touchdown_constraint and servo.mpc.contact_sampling == "interval"
    assert servo.mpc.relanding_tilt_rad == 0.0
    assert servo.changes() == {} and servo.label == "standard/jis/servo"
    assert servo.key() != config.key()


def test_scenario_key_takes_30_and_30_0_as_the_same_setting() -> None:
    a = ScenarioConfig(gait="push-recovery", push=_push(30, 90))
    b = ScenarioConfig(gait="push-recovery", push=_push(30.0, 90.0))
    assert a == b and a.key() == b.key()
    weights = {"angular_momentum": (1e-4, 1e-4, 1)}  # the default, its last value an int
    assert ScenarioConfig(mpc={"weights": weights}).key() == ScenarioConfig().key()
    assert ScenarioConfig(world={"friction": 1}).key() == ScenarioConfig().key()


def test_the_fall_tilt_keeps_recorded_runs_their_key_and_changes_it_otherwise() -> None:
    """A run recorded before ``fall_tilt_deg`` existed (its config has no such field) keeps
    its key; another tilt is another run, and says so in its label."""
    from pathlib import Path

    results = Path(__file__).resolve().parents[1] / "docs/push-offgrid-speed/v0.3"
    with (results / "results.jsonl").open() as f:
        row = json.loads(f.readline())
    assert "fall_tilt_deg" not in row["config"]
    recorded = ScenarioConfig.from_dict(row["config"])
    assert recorded.key() == row["key"]
    assert ScenarioConfig.from_dict(recorded.to_dict()).key() == row["key"]
    upright = dataclasses.replace(recorded, fall_tilt_deg=180.0)
    assert upright.key() != row["key"] and "fall_tilt_deg=180.0" in upright.label
    assert ScenarioConfig.from_dict(upright.to_dict()) == upright


def test_a_tilted_torso_is_a_fall_only_past_the_scenarios_tilt() -> None:
    """:func:`jis_gym.loop.fall_reason` at a 60° torso: a fall at the default 45°, none with
    the tilt criterion off (the CoM and the contacts still decide)."""
    from types import SimpleNamespace

    from jis_gym.loop import FALL_TILT_DEG, fall_reason

    standing = SimpleNamespace(com=np.array([0.0, 0.0, 0.7]), other_contact=False)
    tilt = math.radians(60.0)
    assert FALL_TILT_DEG == 45.0
    assert "torso tilt 60.0 deg > 45 deg" in fall_reason(standing, tilt)
    assert fall_reason(standing, tilt, max_tilt_deg=180.0) is None
    lying = SimpleNamespace(com=np.array([0.0, 0.0, 0.3]), other_contact=False)
    assert "CoM height" in fall_reason(lying, tilt, max_tilt_deg=180.0)


def test_scenario_config_key_and_roundtrip() -> None:
    a = ScenarioConfig(gait="push-recovery", push=_push(30.0, 90.0))
    b = ScenarioConfig(gait="push-recovery", push=_push(30.0, 90.0), name="x")
    c = ScenarioConfig(gait="push-recovery", push=_push(40.0, 90.0))
    assert a.key() == b.key() != c.key()
    assert ScenarioConfig.from_dict(a.to_dict()) == a
    assert a.push.magnitude_n == 30.0 and ScenarioConfig().push is None
    assert a.mpc.tracking == "feasibility" and a.label.endswith("/push30N@90deg")
    assert ScenarioConfig(mpc={"tracking": "zmp", "joint_limits": False}).mpc.joint_limits is False
    paper_key = ScenarioConfig().key()
    assert ScenarioConfig(setup="paper").key() == paper_key
    assert ScenarioConfig(setup="servo").key() != paper_key
    # A change to the setup's own value is the same run; any other is a new one.
    assert ScenarioConfig(mpc={"touchdown_constraint": True}).key() == paper_key
    off = ScenarioConfig(mpc={"touchdown_constraint": False})
    assert off.key() != paper_key and "mpc.touchdown_constraint=False" in off.label
    # Changes of the gait's swing time law and of the setup's touch-down rows.
    q = ScenarioConfig(gait="short-step", gait_config={"swing_time_law": "quintic"},
                       mpc={"touchdown_constraint": False})  # fmt: skip
    assert q.gait_config.swing_time_law == "quintic"
    assert q.gait_config.single_support_s == gait_preset("short-step").single_support_s
    assert q.mpc.touchdown_constraint is False
    assert q.key() != ScenarioConfig(gait="short-step").key()
    assert "gait_config.swing_time_law=quintic" in q.label
    assert "mpc.touchdown_constraint=False" in q.label
    assert q.label.startswith("short-step/jis/paper/")
    servo_touchdown = ScenarioConfig(setup="servo", mpc={"touchdown_constraint": True}).mpc
    assert servo_touchdown.touchdown_constraint is True and servo_touchdown.feedback == "internal"
    sampled = ScenarioConfig(setup="servo", mpc={"contact_sampling": "sample"})
    assert sampled.mpc.contact_sampling == "sample"
    assert sampled.key() != ScenarioConfig(setup="servo").key()
    assert "mpc.contact_sampling=sample" in sampled.label
    # The paper setup samples (17) as written and lands tilted soles again: held over the
    # interval with no re-landing is a new run, labelled by what it changes.
    held = ScenarioConfig(mpc={"contact_sampling": "interval", "relanding_tilt_rad": 0.0})
    assert held.mpc.contact_sampling == "interval" and held.mpc.relanding_tilt_rad == 0.0
    assert held.changes() == {"mpc.contact_sampling": "interval", "mpc.relanding_tilt_rad": 0.0}
    assert held.key() != paper_key and "mpc.relanding_tilt_rad=0.0" in held.label
    assert ScenarioConfig(mpc={"contact_sampling": "sample"}).key() == paper_key
    # The ZMP height model: constant z_c (eq. 10) is the default; eq. (6) is a new run.
    assert ScenarioConfig(mpc={"zmp_height": "constant"}).key() == paper_key
    aux = ScenarioConfig(mpc={"zmp_height": "auxiliary"})
    assert aux.mpc.zmp_height == "auxiliary"
    assert aux.key() != paper_key and "mpc.zmp_height=auxiliary" in aux.label


def _every_kind_of_setting() -> ScenarioConfig:
    """A run that changes something at every level of the nesting."""
    return ScenarioConfig(
        gait="long-step", setup="servo", controller="jis",
        gait_config={"num_steps": 6, "swing_time_law": "quintic", "zmp_box_m": (0.08, 0.1)},
        mpc={"joint_limits": False, "tracking": "zmp",
             "weights": {"feasibility": 1.0, "angular_momentum": (1e-3, 1e-3, 2.0)},
             "step_adaptation": {"trigger_margin": 0.3, "max_shift_m": (0.1, 0.15)}},
        world={"friction": 0.8, "contact_solref": (0.02, 1.0)},
        push=_push(40.0, 90.0, start_s=2.5, duration_s=0.2),
        max_duration_s=4.0, settle_after_s=0.5, name="every setting",
    )  # fmt: skip


def test_scenario_config_round_trips_through_json() -> None:
    """``from_dict(to_dict())`` is the same run, also through JSON (tuples become lists
    there and tuples again): nested dataclasses, tuples, the push, and for both setups."""
    for config in (ScenarioConfig(), ScenarioConfig(setup="servo"), _every_kind_of_setting()):
        data = config.to_dict()
        assert ScenarioConfig.from_dict(data) == config
        parsed = json.loads(json.dumps(data, allow_nan=False))
        again = ScenarioConfig.from_dict(parsed)
        assert again == config and again.key() == config.key() and again.label == config.label
        assert isinstance(again.world.contact_solref, tuple)
        assert isinstance(again.mpc.weights.joint_position, tuple)
    config = _every_kind_of_setting()
    data = config.to_dict()  # nested, JSON-ready
    assert data["gait_config"]["num_steps"] == 6 and data["gait_config"]["zmp_box_m"] == [0.08, 0.1]
    assert data["mpc"]["weights"]["feasibility"] == 1.0 and data["mpc"]["joint_limits"] is False
    assert data["mpc"]["step_adaptation"]["max_shift_m"] == [0.1, 0.15]
    assert data["world"]["contact_solref"] == [0.02, 1.0]
    assert data["push"] == {"angle_deg": 90.0, "magnitude_n": 40.0, "start_s": 2.5,
                            "duration_s": 0.2}  # fmt: skip
    assert ScenarioConfig().to_dict()["push"] is None
    assert config.mpc.step_adaptation == StepAdaptationConfig(
        trigger_margin=0.3, max_shift_m=(0.1, 0.15)
    )


def test_scenario_key_changes_iff_a_setting_changes(monkeypatch: pytest.MonkeyPatch) -> None:
    """The key hashes every resolved setting, nested (the name aside): one changed setting
    at any level is a new run, a change to the reference's own value or of the name is not,
    and neither is the way the settings are given (changes or whole instances)."""
    base = ScenarioConfig(gait="push-recovery", push=_push(30.0, 90.0))
    same = [
        ScenarioConfig(gait="push-recovery", push=_push(30.0, 90.0), name="renamed"),
        ScenarioConfig(gait="push-recovery", push=_push(30.0, 90.0), setup="paper",
                       controller="jis", max_duration_s=None, settle_after_s=1.0),
        ScenarioConfig(gait="push-recovery", push=_push(30.0, 90.0),
                       gait_config={"num_steps": gait_preset("push-recovery").num_steps},
                       mpc={"joint_limits": True, "weights": {"feasibility": 0.5}},
                       world={"friction": 1.0}),
        ScenarioConfig(gait="push-recovery", push=_push(30.0, 90.0),
                       gait_config=gait_preset("push-recovery"),
                       mpc=MPCConfig(com_height=gait_preset("push-recovery").com_height_m),
                       world=loop_setup("paper").world),
        ScenarioConfig.from_dict(base.to_dict()),
    ]  # fmt: skip
    assert all(c.key() == base.key() for c in same), [c.label for c in same]
    changed = {
        "setup": {"setup": "servo"},
        "controller": {"controller": "ismpc"},
        "gait": {"gait": "standard"},
        "gait_config": {"gait_config": {"num_steps": 6}},
        "gait_config.swing_time_law": {"gait_config": {"swing_time_law": "quintic"}},
        "mpc.joint_limits": {"mpc": {"joint_limits": False}},
        "mpc.weights": {"mpc": {"weights": {"feasibility": 1.0}}},
        "mpc.step_adaptation": {"mpc": {"step_adaptation": {}}},
        "mpc.step_adaptation.trigger_margin": {"mpc": {"step_adaptation": {"trigger_margin": 0.3}}},
        "world.friction": {"world": {"friction": 0.8}},
        "world.contact_solref": {"world": {"contact_solref": (0.02, 1.0)}},
        "push.magnitude_n": {"push": _push(40.0, 90.0)},
        "push.angle_deg": {"push": _push(30.0, 180.0)},
        "push.start_s": {"push": _push(30.0, 90.0, start_s=2.0)},
        "push.duration_s": {"push": _push(30.0, 90.0, duration_s=0.2)},
        "push": {"push": None},
        "max_duration_s": {"max_duration_s": 5.0},
        "settle_after_s": {"settle_after_s": 2.0},
    }  # fmt: skip
    keys = {"base": base.key()}
    for what, change in changed.items():
        settings = {"gait": "push-recovery", "push": _push(30.0, 90.0)} | change
        keys[what] = ScenarioConfig(**settings).key()
    assert len(set(keys.values())) == len(keys), keys
    # A gait changed in its preset is a new run too: the key holds the resolved plan.
    from jis_gym.gait import config as gait_config

    with monkeypatch.context() as m:
        m.setitem(gait_config.GAIT_PRESETS, "push-recovery",
                  gait_preset("push-recovery", stop_step_fraction=1.0))  # fmt: skip
        assert ScenarioConfig(gait="push-recovery", push=_push(30.0, 90.0)).key() != base.key()
    assert ScenarioConfig(gait="push-recovery", push=_push(30.0, 90.0)).key() == base.key()


def test_changes_are_resolved_against_the_gait_and_the_setup() -> None:
    """A mapping of changes applies to its reference: ``gait_config`` to the named gait's
    preset, ``mpc`` to the setup's MPC at the gait's CoM height, ``world`` to the setup's
    world; a whole instance is taken as it is."""
    ablation = ScenarioConfig(gait="long-step", mpc={"joint_limits": False})
    assert ablation.mpc.com_height == 0.76 == ablation.gait_config.com_height_m
    assert ablation.mpc == dataclasses.replace(MPCConfig(), com_height=0.76, joint_limits=False)
    assert ablation.reference_mpc() == MPCConfig(com_height=0.76)
    assert ablation.changes() == {"mpc.joint_limits": False}
    assert ablation.label == "long-step/jis/paper/mpc.joint_limits=False"
    six = ScenarioConfig(gait="long-step", gait_config={"num_steps": 6})
    assert six.gait_config == gait_preset("long-step", num_steps=6)
    assert six.gait_config.velocity_mps == gait_preset("long-step").velocity_mps == 0.5
    servo = ScenarioConfig(gait="long-step", setup="servo", mpc={"joint_limits": False},
                           world={"friction": 0.6})  # fmt: skip
    assert servo.mpc == loop_setup("servo").mpc_config(com_height=0.76, joint_limits=False)
    assert servo.world == dataclasses.replace(loop_setup("servo").world, friction=0.6)
    paper_world = ScenarioConfig(world={"friction": 0.6}).world
    assert paper_world.friction == 0.6 and paper_world.physics_dt_s == 0.005
    assert paper_world.actuation == "acceleration"
    # The MPC's CoM height follows a changed gait height.
    higher = ScenarioConfig(gait_config={"com_height_m": 0.8})
    assert higher.mpc.com_height == 0.8 and higher.changes() == {"gait_config.com_height_m": 0.8}
    # Nested changes: the MPC's weights and the step adaptation, over the setup's.
    nested = ScenarioConfig(
        setup="servo",
        mpc={"weights": {"feasibility": 1.0}, "step_adaptation": {"trigger_margin": 0.3}},
    )
    assert nested.mpc.weights == MPCWeights(feasibility=1.0)
    assert nested.mpc.step_adaptation == StepAdaptationConfig(trigger_margin=0.3)
    assert nested.mpc.feedback == "internal"
    assert nested.changes()["mpc.weights.feasibility"] == 1.0
    # A whole instance is used as given, not merged with the setup's.
    own = MPCConfig(contact_sampling="interval")
    assert ScenarioConfig(setup="servo", mpc=own).mpc == own
    assert ScenarioConfig(setup="servo", mpc=own).mpc.feedback == "measured"
    # The velocity gait: the commanded velocity, the first step towards a sideways motion,
    # the steps of the timing rule (0.316 m/s: 0.95 s; at 0.3 m/s or less: the standard's).
    sideways = ScenarioConfig(gait="velocity", gait_config={"lateral_velocity_mps": -0.1})
    assert sideways.gait_config.lateral_velocity_mps == -0.1
    assert sideways.gait_config.first_support == "left"
    assert (sideways.gait_config.single_support_s, sideways.gait_config.double_support_s) == (
        0.66, 0.29)
    slow = ScenarioConfig(gait="velocity", gait_config={"velocity_mps": 0.2,
                                                        "lateral_velocity_mps": -0.1})
    assert slow.gait_config.single_support_s == gait_preset("standard").single_support_s
    assert ScenarioConfig(gait="velocity").gait_config == gait_preset("velocity")


def test_replace_nested_changes_nested_dataclasses() -> None:
    from jis_gym.config import changed_fields, replace_nested

    base = MPCConfig()
    new = replace_nested(base, {"weights": {"feasibility": 1.0, "angular_momentum": [0, 0, 2]},
                                "step_adaptation": {"max_shift_m": [0.1, 0.1]}})  # fmt: skip
    assert base == MPCConfig()  # a copy
    assert new.weights == MPCWeights(feasibility=1.0, angular_momentum=(0, 0, 2))
    assert isinstance(new.weights.angular_momentum, tuple)  # a list becomes a tuple
    assert new.step_adaptation == StepAdaptationConfig(max_shift_m=(0.1, 0.1))  # from None
    assert new.tracking == base.tracking and new.feedback == base.feedback
    assert changed_fields(new, base) == {
        "weights.feasibility": 1.0, "weights.angular_momentum": (0, 0, 2),
        "step_adaptation": "on", "step_adaptation.max_shift_m": (0.1, 0.1),
    }  # fmt: skip
    # Changes of an existing nested value keep its other fields; None removes it.
    newer = replace_nested(new, {"step_adaptation": {"trigger_margin": 0.3}})
    assert newer.step_adaptation == StepAdaptationConfig(trigger_margin=0.3, max_shift_m=(0.1, 0.1))
    assert changed_fields(newer, new) == {"step_adaptation.trigger_margin": 0.3}
    assert replace_nested(newer, {"step_adaptation": None}).step_adaptation is None
    assert replace_nested(base, {"step_adaptation": {}}).step_adaptation == StepAdaptationConfig()
    whole = MPCWeights(foot_pose=100.0)
    assert replace_nested(base, {"weights": whole}).weights is whole
    assert replace_nested(base, {}) == base
    # Errors name the field's path and list the valid fields.
    with pytest.raises(ValueError, match="weights.feasibility"):
        replace_nested(base, {"weights": {"feasibility": -1.0}})
    with pytest.raises(ValueError, match="trigger_margin"):
        replace_nested(base, {"step_adaptation": {"trigger_margin": 1.0}})
    with pytest.raises(ValueError, match=r"unknown field\(s\) W_f; valid fields: acceleration, "
                                         r"feasibility"):  # fmt: skip
        replace_nested(base, {"weights": {"W_f": 1.0}})
    with pytest.raises(ValueError, match="unknown field.*margin.*trigger_margin"):
        replace_nested(base, {"step_adaptation": {"margin": 0.5}})
    with pytest.raises(ValueError, match="expected a mapping"):
        replace_nested(base, [("tracking", "zmp")])


# ----------------------------------------------------------------------------- CLI options
def test_cli_lists_every_setting(capsys) -> None:
    """``jis-eval gait --help`` has an option per field (nested ones too) and the aliases."""
    from jis_gym.cli import _eval_parser

    with pytest.raises(SystemExit) as info:
        _eval_parser().parse_args(["gait", "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for option in ("--mpc.contact-sampling", "--mpc.touchdown-constraint",
                   "--no-mpc.touchdown-constraint", "--mpc.relanding-tilt-rad", "--mpc.zmp-height",
                   "--mpc.weights.feasibility", "--mpc.step-adaptation.trigger-margin",
                   "--world.contact-solref", "--world.friction", "--gait.swing-time-law",
                   "--gait.stop-step-fraction", "--setup", "--adapt-steps", "--steps", "--speed",
                   "--lateral-speed", "--yaw-rate", "--track", "--joint-limits",
                   "--no-joint-limits", "--friction", "--contact", "--physics-dt"):  # fmt: skip
        assert re.search(rf"(^|[\s,]){re.escape(option)}\b", out), option
    assert "{sample,interval}" in out  # the choices of a Literal
    for gone in ("--contact-time-constant", "--touchdown ", "--relanding-tilt ", "--lag"):
        assert gone not in out


def test_cli_options_give_nested_changes() -> None:
    from jis_gym.cli import _eval_parser, scenario_settings

    parser = _eval_parser()
    args = parser.parse_args(["gait", "long-step", "--no-joint-limits"])
    assert scenario_settings(args) == {
        "setup": "paper", "mpc": {"joint_limits": False}, "world": {},
    }  # fmt: skip
    assert ScenarioConfig(gait="long-step", **scenario_settings(args)).mpc.joint_limits is False
    assert scenario_settings(parser.parse_args(["gait", "standard", "--joint-limits"]))["mpc"] == {
        "joint_limits": True
    }
    assert scenario_settings(parser.parse_args(["gait", "standard"])) == {
        "setup": "paper", "mpc": {}, "world": {},
    }  # fmt: skip
    args = parser.parse_args([
        "gait", "velocity", "--setup", "servo", "--steps", "6", "--speed", "0.2",
        "--lateral-speed", "-0.1", "--gait.swing-time-law", "quintic", "--track", "zmp",
        "--mpc.contact-sampling", "sample", "--no-mpc.touchdown-constraint",
        "--mpc.weights.feasibility", "1", "--mpc.weights.angular-momentum", "0", "0", "2",
        "--adapt-steps", "--friction", "0.8", "--world.contact-solref", "0.02", "1",
        "--physics-dt", "0.002",
    ])  # fmt: skip
    settings = scenario_settings(args)
    assert settings == {
        "setup": "servo",
        "gait_config": {"num_steps": 6, "velocity_mps": 0.2, "lateral_velocity_mps": -0.1,
                        "swing_time_law": "quintic"},
        "mpc": {"tracking": "zmp", "contact_sampling": "sample", "touchdown_constraint": False,
                "weights": {"feasibility": 1.0, "angular_momentum": (0.0, 0.0, 2.0)},
                "step_adaptation": {}},
        "world": {"friction": 0.8, "contact_solref": (0.02, 1.0), "physics_dt_s": 0.002},
    }  # fmt: skip
    config = ScenarioConfig(gait="velocity", **settings)
    assert config.gait_config.first_support == "left" and config.gait_config.num_steps == 6
    assert config.mpc.weights.angular_momentum == (0.0, 0.0, 2.0)
    assert config.mpc.step_adaptation == StepAdaptationConfig()
    assert config.mpc.feedback == "internal" and config.world.contact_solref == (0.02, 1.0)
    # push-campaign: the MPC and the world, no gait fields (its --speed and --steps instead).
    args = parser.parse_args(["push-campaign", "--setup", "servo", "--mpc.contact-sampling",
                              "sample", "--friction", "0.8", "--steps", "3"])  # fmt: skip
    assert scenario_settings(args) == {"setup": "servo", "mpc": {"contact_sampling": "sample"},
                               "world": {"friction": 0.8}}  # fmt: skip
    assert args.steps == 3


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["gait", "standard", "--mpc.contact-sampling", "both"], "--mpc.contact-sampling"),
        (["gait", "standard", "--gait.swing-time-law", "cubic"], "--gait.swing-time-law"),
        (["gait", "standard", "--world.friction", "high"], "--world.friction"),
        (["gait", "standard", "--world.contact-solref", "0.02"], "--world.contact-solref"),
        (["gait", "standard", "--setup", "dart"], "--setup"),
        (["push-campaign", "--gait.num-steps", "3"], "--gait.num-steps"),  # not an option there
        (["gait", "standard", "--contact-time-constant", "0.02"], "--contact-time-constant"),
    ],
)
def test_cli_rejects_a_bad_option_naming_it(argv, field, capsys) -> None:
    from jis_gym.cli import eval_main

    with pytest.raises(SystemExit) as info:
        eval_main(argv)
    assert info.value.code == 2
    assert field in capsys.readouterr().err


@pytest.mark.parametrize(
    ("options", "field"),
    [
        (["--world.friction", "7"], "world.friction"),
        (["--friction", "0.05"], "world.friction"),
        (["--world.contact-solref", "0.001", "1"], "world.contact_solref"),
        (["--mpc.relanding-tilt-rad", "0.5"], "mpc.relanding_tilt_rad"),
        (["--steps", "0"], "num_steps"),
        (["--physics-dt", "0.01"], "world.physics_dt_s"),
        (["--contact", "rigid", "--setup", "servo"], "world.contact"),
        (["--controller", "ismpc", "--adapt-steps"], "mpc.step_adaptation"),
    ],
)
def test_cli_rejects_a_bad_setting_with_exit_code_2(options, field, capsys) -> None:
    """A value the option accepts but the config rejects: exit code 2, the field on stderr,
    nothing run."""
    from jis_gym.cli import eval_main

    assert eval_main(["gait", "standard", *options]) == 2
    captured = capsys.readouterr()
    assert field in captured.err and captured.out == ""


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
    res = run_scenario(ScenarioConfig(**HOLD, max_duration_s=0.3))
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


def test_floor_contact_changes_reach_the_simulated_world() -> None:
    """``world.friction`` and ``world.contact_solref`` change the setup's world (and only
    then the run's key and label); the servo setup's hold controller stands on the softer
    floor deeper, as MuJoCo's pyramidal cones soften the normal contact with friction."""
    base = ScenarioConfig(**HOLD, max_duration_s=0.3)
    assert base.world.friction == 1.0 and base.world.contact_solref == (0.01, 1.0)
    slippery = ScenarioConfig(**HOLD, max_duration_s=0.3,
                              world={"friction": 0.6, "contact_solref": (0.012, 1.0)})  # fmt: skip
    world = slippery.world
    assert world.friction == 0.6 and world.contact_solref == (0.012, 1.0)
    assert world.actuation == "position" and world.physics_dt_s == 0.001  # the servo setup's
    assert slippery.key() != base.key() and "world.friction=0.6" in slippery.label
    assert "world.contact_solref=(0.012, 1.0)" in slippery.label
    assert ScenarioConfig(world={"friction": 1.0}).key() == ScenarioConfig().key()
    sole_z = [float(np.mean(run_scenario(c).log.sole_positions[-10:, :, 2])) for c in (
        ScenarioConfig(**HOLD, max_duration_s=0.3, world={"friction": mu})
        for mu in (0.6, 1.2))]  # fmt: skip
    assert sole_z[1] < sole_z[0]


@pytest.mark.parametrize("setup", ["paper", "servo"])
def test_real_jis_mpc_closed_loop_half_second(setup) -> None:
    """The real controller in the loop for 0.5 s of the standard gait (initial double
    support), in either setup."""
    res = run_scenario(
        ScenarioConfig(
            gait="standard", setup=setup, gait_config={"num_steps": 2}, max_duration_s=0.5
        )
    )
    m = res.metrics
    assert m["ticks"] == 50, m
    assert m["success"], m  # no fall while both feet are down
    assert m["qp_failures"] == 0
    assert m["mpc_ms_median"] is not None and m["mpc_ms_median"] > 0
    assert m["zmp_inside_fraction"] is not None and m["zmp_inside_fraction"] > 0.9
    assert set(res.log.qp_status) <= {"solved"}


def test_fall_is_reported() -> None:
    """A push far beyond what standing can take ends the run as a fall."""
    cfg = ScenarioConfig(**HOLD, push=_push(1500.0, start_s=0.05, duration_s=0.2),
                         max_duration_s=3.0)  # fmt: skip
    m = run_scenario(cfg).metrics
    assert not m["success"] and m["fell_at_s"] is not None and m["fell_at_s"] < 3.0
    assert m["fall_reason"]


# ----------------------------------------------------------------------------- campaigns
CALLS: list[str] = []


def fake_run(config: ScenarioConfig) -> dict:
    CALLS.append(config.key())
    if config.push.magnitude_n == 60.0:
        raise RuntimeError("solver exploded")
    return {"scenario": config.label, "success": config.push.magnitude_n < 50.0,
            "fell_at_s": None}  # fmt: skip


def interrupting_run(config: ScenarioConfig) -> dict:
    if len(CALLS) == 2:
        raise KeyboardInterrupt
    return fake_run(config)


def _four_configs():
    return push_campaign_configs(["test-hold"], directions_deg=[0.0],
                                 forces_n=[30.0, 40.0, 50.0, 60.0])  # fmt: skip


def test_push_campaign_configs_share_the_settings() -> None:
    """The grid: controllers × directions × forces, each with the campaign's push and gait
    (speed, steps) and the shared ScenarioConfig settings (setup, MPC, world, gait)."""
    configs = push_campaign_configs(
        ["jis", "ismpc"], directions_deg=[0.0, 90.0], forces_n=[30.0, 40.0, 50.0],
        push_time_s=2.5, push_duration_s=0.2, speed_mps=0.3, num_steps=6, setup="servo",
        mpc={"joint_limits": False}, world={"friction": 0.8},
        gait_config={"swing_time_law": "quintic"},
    )  # fmt: skip
    assert len(configs) == 12 and len({c.key() for c in configs}) == 12
    assert [(c.controller, c.push.angle_deg, c.push.magnitude_n) for c in configs[:4]] == [
        ("jis", 0.0, 30.0), ("jis", 0.0, 40.0), ("jis", 0.0, 50.0), ("jis", 90.0, 30.0)
    ]  # fmt: skip
    for c in configs:
        assert c.gait == "push-recovery" and c.setup == "servo"
        assert (c.push.start_s, c.push.duration_s) == (2.5, 0.2)
        g = c.gait_config
        assert (g.velocity_mps, g.num_steps, g.swing_time_law) == (0.3, 6, "quintic")
        assert c.mpc.joint_limits is False and c.mpc.feedback == "internal"
        assert c.world.friction == 0.8
    # The defaults: Section VII-C's push gait at 0.2 m/s, 8 steps, in the paper setup.
    (plain,) = push_campaign_configs(["jis"], directions_deg=[180.0], forces_n=[60.0])
    assert plain.setup == "paper" and plain.push == _push(60.0, 180.0, start_s=3.0)
    assert plain.gait_config == gait_preset("push-recovery", num_steps=8, velocity_mps=0.2)
    assert plain.changes() == {"gait_config.num_steps": 8}  # the preset's plan is longer
    with pytest.raises(ValueError, match="mpc.contact_sampling"):
        push_campaign_configs(["jis"], directions_deg=[0.0], forces_n=[30.0],
                              mpc={"contact_sampling": "both"})  # fmt: skip


def test_row_push_reads_a_result_row() -> None:
    def row(push):
        return {"config": ScenarioConfig(gait="push-recovery", push=push).to_dict()}

    assert row_push(row(_push(60.0, 90.0))) == (60.0, 90.0)
    assert row_push(row(_push(60.0, -90.0))) == (60.0, 270.0)  # direction in [0, 360)
    assert row_push(row(_push(60.0, 720.0))) == (60.0, 0.0)
    assert row_push(row(None)) is None and row_push(row(_push(0.0, 90.0))) is None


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
    assert err[0]["config"]["push"]["magnitude_n"] == 60.0 and row_push(err[0]) == (60.0, 0.0)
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
    cfg = ScenarioConfig(gait="push-recovery", controller=ctrl, push=_push(force, angle))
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

    hold = ["--controller", "test-hold", "--setup", "servo", "--steps", "2"]
    argv = ["gait", "standard", *hold, "--max-duration", "0.2", "--json",
            str(tmp_path / "r.json"), "--plot", str(tmp_path / "p.png")]  # fmt: skip
    assert eval_main(argv) == 0
    out = capsys.readouterr().out
    assert "SUCCESS" in out and "ZMP in support" in out and "arm swing" in out
    assert "setup servo" in out and "settings changed   gait_config.num_steps = 2" in out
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
    config = ScenarioConfig.from_dict(run["config"])
    assert config.key() == run["key"] and config.setup == "servo"
    assert run["config"]["gait_config"]["num_steps"] == 2 and run["config"]["push"] is None
    assert len(run["log"]["time"]) == 20 and len(run["footsteps"]) >= 2
    fall = ["gait", "standard", *hold, "--push-force", "1500", "--push-time", "0.05",
            "--push-duration", "0.2", "--max-duration", "3"]  # fmt: skip
    assert eval_main(fall) == 1
    assert "FELL" in capsys.readouterr().out
    floor = ["gait", "standard", *hold, "--max-duration", "0.1", "--friction", "0.8",
             "--world.contact-solref", "0.02", "1"]  # fmt: skip
    assert eval_main(floor) == 0
    assert "friction 0.8, contact time constant 20 ms" in capsys.readouterr().out
    assert eval_main(floor[:-3] + ["--world.contact-solref", "0.001", "1"]) == 2
    assert "world.contact_solref" in capsys.readouterr().err


def test_cli_push_campaign(tmp_path, capsys) -> None:
    from jis_gym.cli import eval_main

    assert eval_main(["push-campaign", "--controller", "lqr", "--out", str(tmp_path)]) == 2
    assert "valid names" in capsys.readouterr().err
    argv = ["push-campaign", "--controller", "test-hold", "--setup", "servo", "--workers", "2",
            "--out", str(tmp_path), "--directions", "0", "180", "--forces", "30", "--steps",
            "1", "--push-time", "0.2", "--friction", "0.8", "--no-progress"]  # fmt: skip
    assert eval_main(argv) == 0
    out = capsys.readouterr().out
    assert "2 runs" in out and "maximum sustained push force" in out
    rows = load_results(tmp_path)
    assert len(rows) == 2 and (tmp_path / "push_radial.png").exists()
    assert sorted(row_push(r) for r in rows) == [(30.0, 0.0), (30.0, 180.0)]
    for r in rows:
        config = ScenarioConfig.from_dict(r["config"])
        assert config.setup == "servo" and config.world.friction == 0.8
        assert config.gait_config.num_steps == 1 and config.push.start_s == 0.2
    meta = json.loads((tmp_path / "campaign.json").read_text())
    assert meta["setup"] == "servo" and meta["world"] == {"friction": 0.8}
    assert eval_main(argv) == 0  # resumed: nothing to do
    assert "2 already done, 0 computed" in capsys.readouterr().out


def test_push_on_model_rejects_bad_input() -> None:
    from jis_gym.evaluation.scenario import push_on_model

    pushed = ScenarioConfig(gait="push-recovery", gait_config={"num_steps": 4}, setup="paper",
                            push=_push(50.0))  # fmt: skip
    with pytest.raises(ValueError, match="start must be one of"):
        push_on_model(pushed, "dart")
    for no_push in (None, _push(0.0)):
        with pytest.raises(ValueError, match="push must be a push of more than 0 N"):
            push_on_model(dataclasses.replace(pushed, push=no_push))
    with pytest.raises(ValueError, match="controller must be 'jis'"):
        push_on_model(dataclasses.replace(pushed, controller="ismpc"))
    with pytest.raises(ValueError, match="push.start_s must be within the plan"):
        push_on_model(dataclasses.replace(pushed, push=_push(50.0, start_s=60.0)))
