"""evaluation/policy_survival.py: its pairing and its input checks (no simulation)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parents[1] / "evaluation" / "policy_survival.py"
_spec = importlib.util.spec_from_file_location("policy_survival", _PATH)
survival = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(survival)


def test_the_policy_is_paired_with_the_zero_residual_by_seed() -> None:
    walked = {"zero": [True, True, False, False, True], "p": [True, False, True, False]}
    records = [
        {"controller": name, "seed": seed, "walked": ok}
        for name, row in walked.items() for seed, ok in enumerate(row)
    ]  # fmt: skip
    summary = survival.summarize(records, ["zero", "p"])
    # Seed 4 has no run of "p" yet: only the seeds both have are counted.
    assert summary["episodes"] == 4
    assert summary["walked"] == {"zero": 2, "p": 2}
    assert summary["paired"]["p"] == {"both": 1, "base_only": 1, "policy_only": 1, "neither": 1}


def test_bad_input_names_the_option(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit):
        survival.main(["--out", str(tmp_path), "--seeds", "5", "5"])
    assert "--seeds: need 0 <= FIRST < END" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        survival.main(["--out", str(tmp_path), "--workers", "0"])
    assert "--workers must be >= 1" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        survival.main(["--out", str(tmp_path), "--env-kwargs", "gait"])
    assert "--env-kwargs: expected key:value" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        survival.main(["--out", str(tmp_path), "--policy", str(tmp_path / "none")])
    assert "--policy" in (err := capsys.readouterr().err) and "does not exist" in err
