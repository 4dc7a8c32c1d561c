"""Plots: one run's footsteps, CoM and ZMP; a push campaign's radial max-force chart."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from jis_gym.robot import description as desc

__all__ = ["plot_push_radial", "plot_scenario"]


def _save(fig, path) -> Path:
    """Lay out ``fig``, write it to ``path`` (folders created) as PNG, close it."""
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_scenario(result, path: str | Path) -> Path:
    """PNG with the footsteps, CoM and measured ZMP in the x–y plane and against time."""
    from matplotlib.patches import Rectangle

    plt = _pyplot()
    log, metrics = result.log, result.metrics
    fig = plt.figure(figsize=(12, 7))
    ax = fig.add_subplot(2, 1, 1)
    lx, ly = desc.SOLE_SIZE_M
    for fs in result.footsteps:
        x, y = fs["position"][:2]
        c, s = math.cos(fs["yaw"]), math.sin(fs["yaw"])
        corner = (x - 0.5 * (c * lx - s * ly), y - 0.5 * (s * lx + c * ly))
        color = "tab:blue" if fs["foot"] == "left" else "tab:red"
        ax.add_patch(Rectangle(corner, lx, ly, angle=math.degrees(fs["yaw"]), fill=False,
                               edgecolor=color, lw=1.2))  # fmt: skip
        ax.text(x, y, str(fs["index"]), fontsize=7, ha="center", va="center", color=color)
    if len(log):
        ax.plot(log.com[:, 0], log.com[:, 1], "k-", lw=1.5, label="CoM")
        ax.plot(log.zmp[:, 0], log.zmp[:, 1], ".", color="tab:green", ms=2, label="ZMP (measured)")
        out = ~log.zmp_inside & log.contact.any(axis=1)
        if out.any():
            ax.plot(log.zmp[out, 0], log.zmp[out, 1], "x", color="tab:orange", ms=4,
                    label="ZMP outside support polygon")  # fmt: skip
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    status = (
        "success"
        if metrics.get("success")
        else (f"FELL at {metrics.get('fell_at_s'):.2f} s ({metrics.get('fall_reason')})")
    )
    ax.set_title(f"{metrics.get('scenario', '')}: {status}")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    for i, axis in enumerate("xy"):
        a = fig.add_subplot(2, 2, 3 + i)
        if len(log):
            a.plot(log.time, log.com[:, i], "k-", lw=1.2, label=f"CoM {axis}")
            a.plot(log.time, log.zmp[:, i], "-", color="tab:green", lw=0.8, label=f"ZMP {axis}")
        for fs in result.footsteps[2:]:
            a.axvline(fs["t_land"], color="0.85", lw=0.6, zorder=0)
        if metrics.get("fell_at_s") is not None:
            a.axvline(metrics["fell_at_s"], color="tab:red", ls="--", label="fall")
        a.set_xlabel("t [s]")
        a.set_ylabel(f"{axis} [m]")
        a.legend(loc="best", fontsize=8)
        a.grid(alpha=0.3)
    return _save(fig, path)


def plot_push_radial(
    summary: dict[str, Any], path: str | Path, *, title: str | None = None
) -> Path:
    """Polar chart of the maximum sustained push force per direction, as the paper's Fig. 4.

    ``summary`` is :func:`jis_gym.evaluation.campaign.summarize_push_campaign`'s output.
    The angle is the direction the push comes *from* (0° = front, drawn at the top;
    90° = from the left, drawn on the left); the radius is the force [N]. One filled
    region per controller, overlaid.
    """
    plt = _pyplot()
    fig = plt.figure(figsize=(6.5, 6.5))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(1)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    rmax = 0.0
    for i, (ctrl, per_dir) in enumerate(summary["max_force"].items()):
        dirs = sorted(per_dir, key=float)
        theta = np.radians([float(d) for d in dirs])
        r = np.array([per_dir[d] or 0.0 for d in dirs], dtype=float)
        if len(theta) == 0:
            continue
        theta = np.append(theta, theta[0])
        r = np.append(r, r[0])
        color = colors[i % len(colors)]
        ax.fill(theta, r, color=color, alpha=0.3)
        ax.plot(theta, r, "o-", color=color, lw=1.5, ms=3, label=ctrl)
        rmax = max(rmax, float(r.max()))
    forces = summary.get("forces_n") or []
    ax.set_rmax(max(rmax, max(forces, default=0.0)) * 1.05 or 1.0)
    ax.set_thetagrids(np.arange(0, 360, 30))
    ax.set_title(title or "maximum sustained push force [N]\n(angle: where the push comes from; "
                 "0° front, 90° left)", fontsize=10)  # fmt: skip
    ax.legend(loc="lower right", bbox_to_anchor=(1.15, -0.05))
    return _save(fig, path)
