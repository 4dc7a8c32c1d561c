"""evaluation/robustness.py: its runs and its table (no simulation)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parents[1] / "evaluation" / "robustness.py"
_spec = importlib.util.spec_from_file_location("robustness", _PATH)
robustness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(robustness)


def test_one_unperturbed_run_and_one_nudge_per_direction() -> None:
    configs = robustness.robustness_configs(
        ["standard", "long-step"], directions_deg=[0.0, 90.0], force_n=2.0, time_s=1.5,
        setup="servo", world={"friction": 0.8}, mpc={"contact_sampling": "sample"},
    )  # fmt: skip
    assert [c.gait for c in configs] == ["standard"] * 3 + ["long-step"] * 3
    assert configs[0].push is None and configs[3].push is None
    assert [c.push.magnitude_n for c in configs[1:3]] == [2.0, 2.0]
    assert [c.push.angle_deg for c in configs[1:3]] == [0.0, 90.0]
    assert all((c.push.start_s, c.push.duration_s) == (1.5, 0.1) for c in configs[1:3])
    assert all(c.world.friction == 0.8 and c.setup == "servo" for c in configs)
    assert all(c.mpc.contact_sampling == "sample" for c in configs)
    assert len({c.key() for c in configs}) == 6
    assert robustness.robustness_configs(["standard"], directions_deg=[])[0].setup == "paper"


def test_table_counts_the_nudged_runs_that_walk() -> None:
    configs = robustness.robustness_configs(["standard"], directions_deg=[0.0, 90.0, 180.0])
    outcomes = [(True, None), (True, None), (False, 4.25), (True, None)]
    rows = [
        {"key": c.key(), "config": c.to_dict(), "status": "ok",
         "metrics": {"success": ok, "fell_at_s": t}}
        for c, (ok, t) in zip(configs, outcomes, strict=True)
    ]  # fmt: skip
    table = robustness.summarise(rows, ["standard"], {c.key() for c in configs})
    assert "| standard | walks | 2 / 3 | 4.25 |" in table


def test_bad_input_names_the_option(capsys) -> None:
    with pytest.raises(SystemExit):
        robustness.main(["--out", "x", "--force", "0"])
    assert "--force must be > 0 N" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        robustness.main(["--out", "x", "--friction", "7"])
    assert "world.friction" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        robustness.main(["--out", "x", "--mpc.contact-sampling", "both"])
    assert "--mpc.contact-sampling" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        robustness.main(["--out", "x", "--setup", "dart"])
    assert "--setup" in capsys.readouterr().err


def test_options_change_the_setup_field_by_field(monkeypatch) -> None:
    """``--friction`` (``--world.friction``), ``--contact``, ``--physics-dt`` and the
    generated ``--mpc.*`` / ``--world.*`` options reach every run."""
    seen = {}

    def fake_campaign(configs, out, *, workers):
        seen.update(configs=configs, out=out, workers=workers)
        return type("Result", (), {"rows": []})()

    monkeypatch.setattr(robustness, "run_campaign", fake_campaign)
    argv = ["--out", "x", "--gaits", "standard", "--directions", "90", "--friction", "0.8",
            "--contact", "rigid", "--physics-dt", "0.01", "--no-mpc.touchdown-constraint",
            "--world.contact-solref", "0.02", "1", "--workers", "1"]  # fmt: skip
    assert robustness.main(argv) == 0
    configs = seen["configs"]
    assert len(configs) == 2 and seen["workers"] == 1
    for c in configs:
        assert c.setup == "paper"
        assert c.changes() == {
            "mpc.touchdown_constraint": False, "world.friction": 0.8,
            "world.contact_solref": (0.02, 1.0), "world.contact": "rigid",
            "world.physics_dt_s": 0.01,
        }  # fmt: skip
