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
        setup="paper", friction=0.8,
    )  # fmt: skip
    assert [c.gait for c in configs] == ["standard"] * 3 + ["long-step"] * 3
    assert [c.push_force_n for c in configs[:3]] == [0.0, 2.0, 2.0]
    assert [c.push_angle_deg for c in configs[1:3]] == [0.0, 90.0]
    assert all(c.friction == 0.8 and c.setup == "paper" for c in configs)
    assert len({c.key() for c in configs}) == 6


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
    assert "friction" in capsys.readouterr().err
