"""jis-gym: Joint-Level IS-MPC for HRP-4 in MuJoCo, as a Gymnasium environment."""

import os as _os
import sys as _sys

# Headless default for offscreen rendering: EGL works through Mesa without a display.
# Set before anything imports mujoco; a user's own MUJOCO_GL always wins.
if _sys.platform.startswith("linux") and not _os.environ.get("DISPLAY"):
    _os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
