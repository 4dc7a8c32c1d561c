"""evaluation/ismpc_loop_sweep.py: its input checks name the option (no simulation)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parents[1] / "evaluation" / "ismpc_loop_sweep.py"
_spec = importlib.util.spec_from_file_location("ismpc_loop_sweep", _PATH)
sweep = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sweep)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--tau", "0"], "--tau: every time constant must be > 0 s"),
        (["--gait", "box"], "--gait: not JSON"),
        (["--gait", "[0.18, 0.1]"], "--gait: expected a JSON object of GaitConfig fields"),
        (["--gait", '{"zmp_box_m": 3}'], "--gait: gait_config: zmp_box_m must be a tuple"),
    ],
)
def test_bad_input_names_the_option(tmp_path, capsys, options, message) -> None:
    with pytest.raises(SystemExit):
        sweep.main(["--out", str(tmp_path / "sweep"), *options])
    assert message in capsys.readouterr().err
    assert not (tmp_path / "sweep").exists(), "nothing is run or written on bad input"
