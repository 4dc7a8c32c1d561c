"""``benchmarks/bench_tick_floor.py`` times the tick's arithmetic in place and undoes its
wrappers: after a short run the library's functions are its own again."""

from __future__ import annotations

import sys
from pathlib import Path

import pinocchio as pin
import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.mark.slow
def test_floor_is_part_of_the_iteration_and_the_wrappers_are_removed(capsys, monkeypatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import bench_tick_floor

    from jis_gym.robot import model as robot_model

    originals = [getattr(module, name) for module, name, _ in bench_tick_floor.TIMED]
    assert bench_tick_floor.main(["--ticks", "12", "--warmup", "2"]) == 0
    out = capsys.readouterr().out
    floor = float(out.split("floor (sum)")[1].split("median")[1].split("ms")[0])
    iteration = float(out.split("MPC iteration")[1].split("median")[1].split("ms")[0])
    assert 0.0 < floor < iteration
    for group in ("pinocchio", "gram", "cholesky", "dtrsm", "daqp"):
        median = float(out.split(f"  {group} ")[1].split("median")[1].split("ms")[0])
        assert median > 0.0, f"{group} was never timed"
    restored = [getattr(module, name) for module, name, _ in bench_tick_floor.TIMED]
    assert all(a is b for a, b in zip(originals, restored, strict=True))
    assert robot_model._dccrba is pin.computeCentroidalMapTimeVariation
    sys.modules.pop("bench_tick_floor", None)
