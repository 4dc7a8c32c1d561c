"""The README's walking strip ``docs/standard_gait.png``: the standard gait in the default
(`paper`) setup, seen by the tracking camera.

JIS-MPC walks the standard gait (6 steps by default) in closed loop with MuJoCo
(:func:`~jis_gym.evaluation.scenario.start_closed_loop`); at each of the chosen times
(default t = 1.0, 1.8, …, 6.6 s) the ``"track"`` camera renders a 640 × 480 frame, cropped to
rows 30–450 and columns 170–470 (the robot, centred), and the crops are laid side by side:
8 frames make a 2400 × 420 PNG.

    python evaluation/standard_gait_figure.py [--out docs/standard_gait.png]
        [--times 1.0 1.8 2.6 3.4 4.2 5.0 5.8 6.6] [--steps 6]
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from jis_gym.evaluation.scenario import ScenarioConfig, start_closed_loop
from jis_gym.sim.render import FrameRenderer, save_png

#: Frame times [s] of the strip.
DEFAULT_TIMES_S = (1.0, 1.8, 2.6, 3.4, 4.2, 5.0, 5.8, 6.6)
#: Steps of the standard gait walked.
DEFAULT_STEPS = 6
#: Rendered frame size [px] (width, height).
FRAME_SIZE = (640, 480)
#: The crop of each frame: rows and columns (half-open ranges, px).
CROP_ROWS = (30, 450)
CROP_COLS = (170, 470)
DEFAULT_OUT = Path(__file__).resolve().parents[1] / "docs" / "standard_gait.png"


def gait_strip(
    times_s: Sequence[float] = DEFAULT_TIMES_S, steps: int = DEFAULT_STEPS
) -> np.ndarray:
    """``(420, 300 · len(times_s), 3)`` uint8 strip of the cropped frames at ``times_s`` [s].

    Each frame is taken on the first control tick at or after its time (ticks are 10 ms
    apart). ``ValueError`` for no times, negative or unsorted times."""
    times = [float(t) for t in times_s]
    if not times:
        raise ValueError("times_s must hold at least one time")
    if times[0] < 0 or any(b < a for a, b in zip(times, times[1:], strict=False)):
        raise ValueError(f"times_s must be >= 0 s and sorted, got {times}")
    config = ScenarioConfig(gait="standard", gait_config={"num_steps": steps})
    sim, measurement, _plan, controller = start_closed_loop(config)
    tol = 1e-6 * sim.dt
    crops: list[np.ndarray] = []
    (r0, r1), (c0, c1) = CROP_ROWS, CROP_COLS
    with FrameRenderer(sim.model, *FRAME_SIZE) as renderer:
        for t in times:
            while sim.time_s < t - tol:
                out = controller.step(measurement)
                measurement = sim.step(out.q_ref, out.qdot_ref, out.joint_acceleration)
            crops.append(renderer.render(sim.data)[r0:r1, c0:c1])
    return np.concatenate(crops, axis=1)


def main(argv: Sequence[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="PNG to write")
    parser.add_argument("--times", type=float, nargs="+", default=list(DEFAULT_TIMES_S),
                        help="frame times [s], sorted")  # fmt: skip
    parser.add_argument("--steps", type=int, default=DEFAULT_STEPS, help="gait steps")
    args = parser.parse_args(argv)
    path = save_png(args.out, gait_strip(args.times, args.steps))
    print(f"wrote {path}")
    return path


if __name__ == "__main__":
    main()
