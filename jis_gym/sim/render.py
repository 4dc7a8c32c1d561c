"""Offscreen rendering of the world: RGB frames, PNG snapshots and MP4 videos.

Rendering is headless through :class:`mujoco.Renderer`. On Linux without a display,
``import jis_gym`` sets ``MUJOCO_GL=egl`` (Mesa's EGL works without a display) unless the
user already set ``MUJOCO_GL`` (e.g. ``osmesa`` or ``glfw``); import :mod:`jis_gym` before
anything imports :mod:`mujoco` for that default to apply. Frames show the floor and the
robot's visual geoms; its collision volumes are hidden (:func:`scene_option`).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from types import TracebackType

import mujoco
import numpy as np

from jis_gym.sim.visuals import VISUAL_GROUP

#: The world's camera that follows the robot's CoM (see :mod:`jis_gym.sim.world`).
DEFAULT_CAMERA = "track"
#: Geom groups drawn: the world's (0: the floor) and the robot's visual geoms, not its
#: collision volumes (:mod:`jis_gym.sim.visuals`).
DRAWN_GEOM_GROUPS = (0, VISUAL_GROUP)


def scene_option() -> mujoco.MjvOption:
    """Visualisation options of every frame: the drawn geom groups only."""
    option = mujoco.MjvOption()
    option.geomgroup[:] = [group in DRAWN_GEOM_GROUPS for group in range(len(option.geomgroup))]
    return option


def _check_size(model: mujoco.MjModel, width: int, height: int) -> None:
    max_w, max_h = int(model.vis.global_.offwidth), int(model.vis.global_.offheight)
    if not (isinstance(width, int | np.integer) and 1 <= width <= max_w):
        raise ValueError(f"width must be an integer in [1, {max_w}] px, got {width!r}")
    if not (isinstance(height, int | np.integer) and 1 <= height <= max_h):
        raise ValueError(f"height must be an integer in [1, {max_h}] px, got {height!r}")


def _check_camera(model: mujoco.MjModel, camera: str | int) -> None:
    if isinstance(camera, str):
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            names = [model.camera(i).name for i in range(model.ncam)]
            raise ValueError(f"camera {camera!r} is not in the world; cameras: {names}")
    elif not -1 <= int(camera) < model.ncam:
        raise ValueError(f"camera index must be in [-1, {model.ncam}), got {camera}")


class FrameRenderer:
    """One reusable offscreen renderer (creating a GL context per frame is slow).

    Args:
        model: compiled world.
        width, height: frame size [px], at most the world's offscreen buffer (1280 × 960).
        camera: camera name or id; ``"track"`` follows the robot.

    Use as a context manager or call :meth:`close` to free the GL context.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        width: int = 640,
        height: int = 480,
        camera: str | int = DEFAULT_CAMERA,
    ) -> None:
        _check_size(model, width, height)
        _check_camera(model, camera)
        self.model = model
        self.width, self.height = int(width), int(height)
        self.camera = camera
        self._renderer: mujoco.Renderer | None = mujoco.Renderer(model, self.height, self.width)
        self._scene_option = scene_option()

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """``(height, width, 3)`` uint8 RGB frame of ``data``'s current state."""
        if self._renderer is None:
            raise RuntimeError("FrameRenderer is closed")
        self._renderer.update_scene(data, camera=self.camera, scene_option=self._scene_option)
        return self._renderer.render().copy()

    def close(self) -> None:
        """Free the GL context (idempotent)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> FrameRenderer:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __del__(self) -> None:  # best effort; explicit close() is preferred
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown may have torn GL down
            pass


def render_rgb(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    width: int = 640,
    height: int = 480,
    camera: str | int = DEFAULT_CAMERA,
) -> np.ndarray:
    """Render one ``(height, width, 3)`` uint8 RGB frame (opens and closes a renderer)."""
    with FrameRenderer(model, width, height, camera) as renderer:
        return renderer.render(data)


def _check_rgb(rgb: np.ndarray, name: str = "rgb") -> np.ndarray:
    arr = np.asarray(rgb)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
        raise ValueError(f"{name} must be a (H, W, 3) uint8 array, got {arr.shape} {arr.dtype}")
    return arr


def save_png(path: str | Path, rgb: np.ndarray) -> Path:
    """Write an RGB frame as a PNG file; returns the path."""
    import imageio.v3 as iio

    arr = _check_rgb(rgb)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, arr, extension=".png")
    return path


class VideoWriter:
    """Append RGB frames to an H.264 MP4 file (imageio-ffmpeg's bundled ffmpeg).

    Args:
        path: output file.
        fps: frames per second, > 0.

    Frame sizes must be even (H.264 with yuv420p) and all equal.
    """

    def __init__(self, path: str | Path, fps: float = 30.0) -> None:
        if not (np.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be > 0, got {fps}")
        import imageio

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps = float(fps)
        self._shape: tuple[int, ...] | None = None
        self.frames = 0
        self._writer = imageio.get_writer(
            self.path, format="FFMPEG", mode="I", fps=self.fps, codec="libx264",
            pixelformat="yuv420p", macro_block_size=1, ffmpeg_log_level="error",
        )  # fmt: skip

    def append(self, rgb: np.ndarray) -> None:
        if self._writer is None:
            raise RuntimeError("VideoWriter is closed")
        arr = _check_rgb(rgb, "frame")
        if self._shape is None:
            if arr.shape[0] % 2 or arr.shape[1] % 2:
                raise ValueError(f"frame height and width must be even, got {arr.shape[:2]}")
            self._shape = arr.shape
        elif arr.shape != self._shape:
            raise ValueError(f"frame shape {arr.shape} differs from the first {self._shape}")
        self._writer.append_data(arr)
        self.frames += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_mp4(path: str | Path, frames: Iterable[np.ndarray], fps: float = 30.0) -> Path:
    """Write RGB frames as an MP4 video; returns the path."""
    with VideoWriter(path, fps) as writer:
        for frame in frames:
            writer.append(frame)
        if writer.frames == 0:
            raise ValueError("frames must hold at least one frame")
    return Path(path)
