"""evaluation/standard_gait_figure.py: the strip's layout on a two-frame run."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

_PATH = Path(__file__).resolve().parents[1] / "evaluation" / "standard_gait_figure.py"
_spec = importlib.util.spec_from_file_location("standard_gait_figure", _PATH)
figure = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(figure)


def test_two_frames_make_a_strip_of_two_crops(tmp_path: Path) -> None:
    out = figure.main(["--out", str(tmp_path / "strip.png"), "--times", "0.05", "0.1",
                       "--steps", "2"])  # fmt: skip
    strip = iio.imread(out)
    assert strip.shape == (420, 600, 3) and strip.dtype == np.uint8
    left, right = strip[:, :300], strip[:, 300:]
    assert left.mean() > 40 and right.mean() > 40  # lit floor and robot, not a dark frame
    assert not np.array_equal(left, right)  # the second frame is 50 ms later


def test_times_must_be_sorted() -> None:
    with pytest.raises(ValueError, match="sorted"):
        figure.gait_strip([0.1, 0.05])
