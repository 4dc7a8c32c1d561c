"""Why JIS-MPC sustains less than IS-MPC from the front: the push, tick by tick.

On the push-recovery gait (0.2 m/s, right foot swinging first) a 0.1-s push on the torso
arrives at t = 3 s. For each case (direction, force) this script runs both controllers in
the closed loop of :func:`jis_gym.evaluation.scenario.run_scenario` (the same
:class:`~jis_gym.loop.ClosedLoop` and fall checks) and logs, at every 10-ms tick of a
window around the push:

* the measured CoM ``c``, its velocity ``ċ`` and the DCM ``ξ = c + ċ / η``;
* the measured ZMP (floor contact forces), the measured contacts and sole loads, and the
  x-extent of both soles;
* the controller's first predicted ZMP (sample 0 of its horizon) and its whole predicted
  ZMP horizon, against the moving ZMP box of the same samples, and how many of those
  samples sit on a box bound (the active ZMP rows (12) of JIS-MPC's QP: its prediction
  is the QP's own linear ZMP model, so a sample on a bound is an active row);
* the Kalman-filtered CoM and the CoM state the prediction starts from (the same for
  JIS-MPC with ``feedback="measured"``; IS-MPC's LIP starts from its tracker's own CoM plus
  the low-passed deviation, ``jis_gym.ismpc.controller``);
* the CoM acceleration the controller commanded (the Kalman filter's input);
* the centroidal angular momentum of the measured state (Pinocchio);
* the feasibility region ``F = [lower, upper]`` and ``f`` of eq. (18), and the QP status;
* the torso's pitch, and the soles' pitch and roll (a sole rolling on an edge);
* the simulator steps whose joint torques were clipped at the effort limits.

Each run goes on, without the window's logging cost mattering, to ``--run-to`` (or the
fall), so that it says whether and when the robot fell.

Outputs (``--out``): one PNG per case (both controllers overlaid; x and y: DCM, ZMP
against the box and the soles, f against F, angular momentum, torso and sole tilt) and
``summary.json`` (a few numbers per run over the 0.3 s after the push, :func:`summarise`).
The per-tick logs go to ``--raw`` as one ``.npz`` per run (arrays named as in
:func:`run_case`).

Run (from the repository root)::

    python evaluation/push_analysis.py \\
        --out docs/push-analysis --raw out/push-analysis-raw

    # a hypothesis on chosen cases (0 N: the unpushed gait, a control): changes of
    # JIS-MPC's settings (--mpc, as ScenarioConfig(mpc=...)), of the gait (--gait, both
    # controllers walk it) or of IS-MPC's own settings (--ismpc, IsMpcConfig fields):
    python evaluation/push_analysis.py --cases 0:0 0:80 0:100 \\
        --controllers jis --mpc '{"zmp_height": "auxiliary"}' --tag zaux \\
        --out out/push-analysis-raw/hyp-zaux --raw out/push-analysis-raw/hyp-zaux
    python evaluation/push_analysis.py --cases 0:0 0:80 0:100 \\
        --controllers ismpc --ismpc '{"com_feedback_time_constant_s": 0.2}' --tag tau0.2 \\
        --out out/push-analysis-raw/hyp-ismpc-tau0.2 --raw out/push-analysis-raw/hyp-ismpc-tau0.2
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from jis_gym.evaluation.scenario import ScenarioConfig, json_safe, start_closed_loop
from jis_gym.sim.simulator import Push

#: The push of the paper's campaign: at t = 3 s, 0.1 s long.
PUSH_START_S = 3.0
PUSH_DURATION_S = 0.1

#: A predicted ZMP this close to a box bound [m] counts as on it (an active row (12)).
ACTIVE_TOL_M = 1e-4

#: The default cases: forces at which IS-MPC survives and JIS-MPC falls (campaign grid).
DEFAULT_CASES = ("0:80", "0:100", "30:40", "30:70")


@dataclass(frozen=True)
class Case:
    """One push: from ``angle_deg`` (0° = from the front, 90° = from the left), ``force_n``."""

    angle_deg: float
    force_n: float

    @classmethod
    def parse(cls, text: str) -> Case:
        """``"ANGLE:FORCE"``, e.g. ``"0:80"``."""
        try:
            angle, force = (float(s) for s in text.split(":"))
        except ValueError:
            raise argparse.ArgumentTypeError(f"case must be ANGLE:FORCE, got {text!r}") from None
        return cls(angle, force)

    @property
    def name(self) -> str:
        return f"{self.angle_deg:g}deg_{self.force_n:g}N"


class _Probe:
    """Records, at each tick, what a controller computes inside ``step`` but does not return
    through :class:`~jis_gym.evaluation.controllers.ControllerOutput`: its own
    :class:`~jis_gym.mpc.controller.ControlOutput` (with the Kalman-filtered CoM) and the
    CoM state its prediction starts from.

    That start state is the return value of ``JisMpc._com_for_prediction`` (the filtered
    CoM with ``feedback="measured"``) or ``IsMpc._lip_com_state`` (the tracker's own CoM
    plus the low-passed deviation of the filtered one); both take ``(com, com_vel, kin)``.
    The probe wraps these methods on the one instance and leaves their results unchanged.
    """

    def __init__(self, inner: Any) -> None:
        self.output: Any = None
        self.start = (np.full(3, np.nan), np.full(3, np.nan))
        name = "_lip_com_state" if hasattr(inner, "_lip_com_state") else "_com_for_prediction"
        start_state, step = getattr(inner, name), inner.step

        def recorded_start(com, com_vel, kin):
            c, cd = start_state(com, com_vel, kin)
            self.start = (np.array(c, dtype=float), np.array(cd, dtype=float))
            return c, cd

        def recorded_step(q, v, t):
            self.output = step(q, v, t)
            return self.output

        setattr(inner, name, recorded_start)
        inner.step = recorded_step


def _sole_x_extents(sim: Any) -> np.ndarray:
    """``(2, 2)``: the (min, max) world x of the left and right sole boxes' bottom faces."""
    from jis_gym.robot import description as desc

    out = np.empty((2, 2))
    for side, name in enumerate(desc.SOLE_GEOMS):
        g = sim.model.geom(name).id
        sx, sy, sz = sim.model.geom_size[g]
        local = np.array([[a * sx, b * sy, -sz] for a in (1, -1) for b in (1, -1)])
        R = sim.data.geom_xmat[g].reshape(3, 3)
        x = (sim.data.geom_xpos[g] + local @ R.T)[:, 0]
        out[side] = (x.min(), x.max())
    return out


def _pitch(R: np.ndarray) -> float:
    """Pitch [rad] of the rotation ``R`` (positive: its x axis tipped down, leaning forward)."""
    return math.asin(float(np.clip(-R[2, 0], -1.0, 1.0)))


def _roll(R: np.ndarray) -> float:
    """Roll [rad] of the rotation ``R`` (positive: its y axis tipped up, leaning right)."""
    return math.atan2(float(R[2, 1]), float(R[2, 2]))


def _torso_pitch(sim: Any) -> float:
    """The torso body's pitch in the world [rad] (negative: leaning back)."""
    from jis_gym.robot import description as desc

    return _pitch(sim.data.xmat[sim.model.body(desc.TORSO_FRAME).id].reshape(3, 3))


def run_case(
    case: Case, controller: str, *, mpc: dict[str, Any], log_from_s: float, log_to_s: float,
    run_to_s: float | None = None, gait: dict[str, Any] | None = None,
    ismpc: dict[str, Any] | None = None,
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:  # fmt: skip
    """Run one controller on one push; return the per-tick log and the run's outcome.

    The log has one row per tick whose measurement time ``t`` is in
    ``[log_from_s, log_to_s]``, up to the fall: the measured state at ``t`` and what the
    controller planned from it. ``ismpc``: changes of the IS-MPC settings
    (:class:`~jis_gym.ismpc.controller.IsMpcConfig`, e.g. its CoM loop), which a
    :class:`ScenarioConfig` cannot carry: the IS-MPC controller is then rebuilt with them
    on the same start. The run stops at ``run_to_s`` (None: where the
    campaign's does, the plan's end + ``ScenarioConfig.settle_after_s``) or at the fall.
    """
    import pinocchio as pin

    from jis_gym.loop import ClosedLoop
    from jis_gym.robot.model import RobotModel

    push = Push(angle_deg=case.angle_deg, magnitude_n=case.force_n, start_s=PUSH_START_S,
                duration_s=PUSH_DURATION_S)
    config = ScenarioConfig(gait="push-recovery", controller=controller, push=push, mpc=mpc,
                            gait_config=gait or {})
    sim, measurement, plan, ctrl = start_closed_loop(config)
    sim.set_pushes([push])
    if controller == "ismpc" and ismpc:
        from jis_gym.ismpc.controller import IsMpc, IsMpcConfig

        settings = IsMpcConfig.from_mpc_config(config.mpc, **ismpc)
        ctrl.mpc = IsMpc(ctrl.model, plan, settings, measurement.q, sim.dt)
    inner = ctrl.mpc  # JisMpc or IsMpc
    probe = _Probe(inner)
    eta = config.mpc.eta
    C = inner.C
    loop = ClosedLoop(sim, ctrl, measurement)
    momentum_model = RobotModel()  # its own Pinocchio data: the controller's is untouched

    rows: dict[str, list[Any]] = {}

    def put(key: str, value: Any) -> None:
        rows.setdefault(key, []).append(np.asarray(value, dtype=float))

    if run_to_s is None:
        run_to_s = plan.end_time + config.settle_after_s
    fell_at, reason, saturated_before = None, "", sim.saturated_steps
    n_ticks = int(round(run_to_s / sim.dt))
    for _ in range(n_ticks):
        # The measurement the controller acts on, and the soles in it (before the tick).
        m = loop.measurement
        t_tick = m.time_s
        logging = log_from_s - 1e-9 <= t_tick <= log_to_s + 1e-9
        sole_x = _sole_x_extents(sim) if logging else None
        torso_pitch = _torso_pitch(sim) if logging else math.nan
        step = loop.tick()
        out = step.output
        if step.end is not None:
            fell_at, reason = step.measurement.time_s, step.detail
        saturated = sim.saturated_steps - saturated_before
        saturated_before = sim.saturated_steps
        if logging:
            # Everything at t_tick: what the controller planned from m ...
            sample = inner.preview(inner.plan, t_tick)
            b = sample.bounds
            box_min = np.stack([b.x_min[:C], b.y_min[:C]], axis=1)  # (C, 2), samples 0..C-1
            box_max = np.stack([b.x_max[:C], b.y_max[:C]], axis=1)
            zp = np.asarray(out.predicted_zmp, dtype=float)  # (C, 2)
            on_bound = (zp <= box_min + ACTIVE_TOL_M) | (zp >= box_max - ACTIVE_TOL_M)
            region = out.region
            put("t", t_tick)
            put("predicted_zmp", zp)
            put("box_min", box_min)
            put("box_max", box_max)
            put("active_zmp_rows", on_bound.sum(axis=0))  # (2,): x rows, y rows
            put("region_lower", region.lower)
            put("region_upper", region.upper)
            put("f", region.f)
            put("qp_ok", out.ok)
            put("planned_contact", inner.plan.contact_flags(np.array([t_tick]))[0])
            put("commanded_com_acc", inner._last_com_acc)  # the Kalman filter's next input
            # ... the filtered CoM it reports and the CoM state its prediction starts from ...
            put("com_kalman", probe.output.com)
            put("com_velocity_kalman", probe.output.com_velocity)
            put("com_start", probe.start[0])
            put("com_velocity_start", probe.start[1])
            # ... and m itself (the torque clipping is that of the tick's physics steps).
            hg = pin.computeCentroidalMomentum(momentum_model.model, momentum_model.data,
                                               m.q, m.v)  # fmt: skip
            put("com", m.com)
            put("com_velocity", m.com_velocity)
            put("dcm", m.com[:2] + m.com_velocity[:2] / eta)
            put("zmp", m.zmp)
            put("contact", m.contact)
            put("normal_force", m.normal_force)
            put("sole_x", sole_x)
            put("sole_pitch", [_pitch(R) for R in m.sole_rotations])
            put("sole_roll", [_roll(R) for R in m.sole_rotations])
            put("torso_pitch", torso_pitch)
            put("angular_momentum", np.array(hg.angular))
            put("push_force", m.push_force)
            put("torque_saturated_steps", saturated)
        if step.end is not None:
            break

    log = {k: np.stack(v) for k, v in rows.items()}
    outcome = {"fell_at_s": fell_at, "fall_reason": reason, "run_to_s": run_to_s,
               "qp_failures": int(inner.qp_failures)}  # fmt: skip
    return log, outcome


# ---------------------------------------------------------------------------- summary
def _window(log: dict[str, np.ndarray], t0: float, t1: float) -> np.ndarray:
    """Boolean mask of the log rows with ``t0 <= t <= t1``."""
    t = log["t"]
    return (t >= t0 - 1e-9) & (t <= t1 + 1e-9)


def _value_at(log: dict[str, np.ndarray], key: str, t: float) -> Any:
    """``log[key]`` at the last row with time ``<= t`` (None if there is none)."""
    rows = np.flatnonzero(log["t"] <= t + 1e-9)
    return None if rows.size == 0 else log[key][rows[-1]]


def support_hull_x(log: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Per row, the x-extent (min, max) of the soles MuJoCo measures in contact (NaN
    when none is)."""
    contact = log["contact"].astype(bool)[:, :, None]  # (N, 2, 1)
    lo = np.where(contact, log["sole_x"], np.inf)[:, :, 0].min(axis=1)
    hi = np.where(contact, log["sole_x"], -np.inf)[:, :, 1].max(axis=1)
    lo[~np.isfinite(lo)], hi[~np.isfinite(hi)] = np.nan, np.nan
    return lo, hi


def summarise(log: dict[str, np.ndarray], outcome: dict[str, Any],
              after_s: float = 0.3) -> dict[str, Any]:  # fmt: skip
    """The few numbers of one run that the analysis reads: over the ``after_s`` after the
    push starts (``PUSH_START_S``), per axis (x, y)."""
    t0, t1 = PUSH_START_S, PUSH_START_S + after_s
    w = _window(log, t0, t1)
    zmp, box_lo, box_hi = log["zmp"][w], log["box_min"][w, 0], log["box_max"][w, 0]
    zp0 = log["predicted_zmp"][w, 0]
    f, lower, upper = log["f"][w], log["region_lower"][w], log["region_upper"][w]
    excess = np.maximum(lower - f, f - upper)  # > 0: f outside F by that much
    hull_lo, hull_hi = (a[w] for a in support_hull_x(log))
    vel, vel_kf, vel_start = (log[k][w, :2] for k in
                              ("com_velocity", "com_velocity_kalman", "com_velocity_start"))
    qp_ok = log["qp_ok"][w].astype(bool)
    first_out = np.flatnonzero(np.any(excess > 0, axis=1))
    first_fail = np.flatnonzero(~qp_ok)
    ticks = int(w.sum())

    def at(key: str, t: float) -> Any:
        v = _value_at(log, key, t)
        return None if v is None else np.round(np.asarray(v)[:2], 4)

    return {
        **outcome,
        "window_s": [t0, t1], "ticks": ticks,
        "dcm_at": {f"{t:.2f}": at("dcm", t) for t in (t0, t0 + 0.1, t0 + 0.2, t1)},
        "com_velocity_at": {f"{t:.2f}": at("com_velocity", t)
                            for t in (t0, t0 + 0.1, t0 + 0.2, t1)},  # fmt: skip
        "dcm_min": np.round(log["dcm"][w].min(axis=0), 4),
        "dcm_max": np.round(log["dcm"][w].max(axis=0), 4),
        # The ZMP: measured, and the controller's first predicted sample, against the box.
        "zmp_min": np.round(np.nanmin(zmp, axis=0), 4),
        "zmp_max": np.round(np.nanmax(zmp, axis=0), 4),
        "zmp_x_behind_box_m": round(float(np.nanmax(box_lo[:, 0] - zmp[:, 0])), 4),
        "zmp_x_behind_box_ticks": int(np.sum(zmp[:, 0] < box_lo[:, 0] - ACTIVE_TOL_M)),
        "zmp_x_heel_margin_min_m": round(float(np.nanmin(zmp[:, 0] - hull_lo)), 4),
        "predicted_zmp0_on_bound_ticks": [
            int(np.sum((zp0[:, a] <= box_lo[:, a] + ACTIVE_TOL_M)
                       | (zp0[:, a] >= box_hi[:, a] - ACTIVE_TOL_M)))  # fmt: skip
            for a in range(2)
        ],
        "active_zmp_rows_mean": np.round(log["active_zmp_rows"][w].mean(axis=0), 2),
        # f against F (eq. 18).
        "f_outside_F_ticks": int(np.sum(np.any(excess > 0, axis=1))),
        "f_outside_F_first_s": None if first_out.size == 0 else float(log["t"][w][first_out[0]]),
        "f_excess_max_m": np.round(excess.max(axis=0), 4),
        "qp_failed_ticks": int(np.sum(~qp_ok)),
        "qp_first_failure_s": None if first_fail.size == 0 else float(log["t"][w][first_fail[0]]),
        # The CoM velocity the controller used against the measured one.
        "com_velocity_kalman_lag_max": np.round(np.abs(vel_kf - vel).max(axis=0), 4),
        "com_velocity_start_lag_max": np.round(np.abs(vel_start - vel).max(axis=0), 4),
        "angular_momentum_min": np.round(log["angular_momentum"][w].min(axis=0), 3),
        "angular_momentum_max": np.round(log["angular_momentum"][w].max(axis=0), 3),
        "torque_saturated_steps": int(log["torque_saturated_steps"][w].sum()),
        "torso_pitch_deg_min": round(math.degrees(float(log["torso_pitch"][w].min())), 2),
        "torso_pitch_deg_at_end": round(math.degrees(float(log["torso_pitch"][w][-1])), 2),
        "sole_pitch_deg_range": np.round(np.degrees([log["sole_pitch"][w].min(axis=0),
                                                     log["sole_pitch"][w].max(axis=0)]), 2),
        "sole_roll_deg_range": np.round(np.degrees([log["sole_roll"][w].min(axis=0),
                                                    log["sole_roll"][w].max(axis=0)]), 2),
    }


# ---------------------------------------------------------------------------- plots
#: Line colours of the controllers in the plots.
COLOURS = {"jis": "tab:blue", "ismpc": "tab:orange"}
LABELS = {"jis": "JIS-MPC", "ismpc": "IS-MPC"}


def plot_case(case: Case, logs: dict[str, dict[str, np.ndarray]],
              outcomes: dict[str, dict[str, Any]], path: Path) -> None:  # fmt: skip
    """One figure per case, both controllers overlaid; columns x and y, rows: CoM and DCM,
    ZMP against the box and the soles in contact, ``f`` against ``F``, the angular
    momentum about the axis that moves that ZMP coordinate (``l_y`` for x, ``l_x`` for y),
    and the tilts: the torso's and the left (stance) sole's pitch (x column) and roll
    (y column; the torso's roll is not logged)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(5, 2, figsize=(12, 13), sharex=True)
    for name, log in logs.items():
        colour, t = COLOURS.get(name, "k"), log["t"]
        fell = outcomes[name]["fell_at_s"]
        label = f"{LABELS.get(name, name)} ({f'fell at {fell:.2f} s' if fell else 'stands'})"
        hull_lo, hull_hi = support_hull_x(log)
        for a, axis_name in enumerate("xy"):
            ax = axes[0, a]
            ax.plot(t, log["dcm"][:, a], color=colour, label=f"{label}: DCM")
            ax.plot(t, log["com"][:, a], color=colour, ls=":", lw=1, label="CoM")
            ax.set_ylabel(f"{axis_name} [m]")

            ax = axes[1, a]
            ax.plot(t, log["zmp"][:, a], color=colour, label="measured ZMP")
            ax.plot(t, log["predicted_zmp"][:, 0, a], color=colour, ls="--", lw=1,
                    label="predicted ZMP (sample 0)")  # fmt: skip
            ax.plot(t, log["box_min"][:, 0, a], color="grey", lw=0.8)
            ax.plot(t, log["box_max"][:, 0, a], color="grey", lw=0.8, label="ZMP box")
            if a == 0:
                ax.plot(t, hull_lo, color="green", lw=0.8, ls="-.")
                ax.plot(t, hull_hi, color="green", lw=0.8, ls="-.", label="soles in contact")
            ax.set_ylabel(f"ZMP {axis_name} [m]")

            ax = axes[2, a]
            ax.plot(t, log["f"][:, a], color=colour, label="f")
            ax.fill_between(t, log["region_lower"][:, a], log["region_upper"][:, a],
                            color=colour, alpha=0.15, label="F")  # fmt: skip
            ax.set_ylabel(f"f_{axis_name} [m]")

            ax = axes[3, a]
            component = 1 if a == 0 else 0
            ax.plot(t, log["angular_momentum"][:, component], color=colour)
            ax.set_ylabel(f"l_{'yx'[a]} [N m s]")

            ax = axes[4, a]
            if a == 0:
                ax.plot(t, np.degrees(log["torso_pitch"]), color=colour, label="torso pitch")
                ax.plot(t, np.degrees(log["sole_pitch"][:, 0]), color=colour, ls=":",
                        label="left sole pitch")  # fmt: skip
                ax.set_ylabel("pitch [deg]")
            else:
                ax.plot(t, np.degrees(log["sole_roll"][:, 0]), color=colour, ls=":",
                        label="left sole roll")  # fmt: skip
                ax.set_ylabel("roll [deg]")
            ax.set_xlabel("t [s]")
    for ax in axes.flat:
        ax.axvspan(PUSH_START_S, PUSH_START_S + PUSH_DURATION_S, color="red", alpha=0.08)
        ax.grid(alpha=0.3)
    for ax in (*axes[:3, 0], axes[4, 0]):
        handles, labels = ax.get_legend_handles_labels()
        seen = dict(zip(labels, handles, strict=True))
        ax.legend(seen.values(), seen.keys(), fontsize=7, loc="best")
    fig.suptitle(f"push {case.force_n:g} N from {case.angle_deg:g}° at t = {PUSH_START_S:g} s "
                 f"(0.1 s, shaded)")  # fmt: skip
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=72)
    plt.close(fig)


# ---------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="See the module docstring for examples.")  # fmt: skip
    parser.add_argument("--cases", nargs="+", type=Case.parse, metavar="ANGLE:FORCE",
                        default=[Case.parse(c) for c in DEFAULT_CASES],
                        help=f"pushes to run (default: {' '.join(DEFAULT_CASES)})")
    parser.add_argument("--controllers", nargs="+", default=["jis", "ismpc"],
                        choices=["jis", "ismpc"])
    parser.add_argument("--mpc", type=json.loads, default={},
                        help="changes of the MPC settings, as JSON (ScenarioConfig(mpc=...))")
    parser.add_argument("--gait", type=json.loads, default={},
                        help="changes of the push gait, as JSON (ScenarioConfig(gait_config=...)"
                             "; both controllers walk it)")
    parser.add_argument("--ismpc", type=json.loads, default={},
                        help="changes of the IS-MPC settings, as JSON (IsMpcConfig fields, "
                             "e.g. '{\"com_feedback_time_constant_s\": 0.2}')")
    parser.add_argument("--tag", default="", help="label of the settings in the summary")
    parser.add_argument("--out", type=Path, default=Path("docs/push-analysis"),
                        help="folder for the PNGs and summary.json")
    parser.add_argument("--raw", type=Path, default=Path("out/push-analysis-raw"),
                        help="folder for the per-tick logs (.npz)")
    parser.add_argument("--log-from", type=float, default=2.9, help="log from this time [s]")
    parser.add_argument("--log-to", type=float, default=3.6, help="log to this time [s]")
    parser.add_argument("--run-to", type=float, default=None,
                        help="run to this time [s] unless the robot falls first (default: "
                             "the campaign's, the plan's end + 1 s)")
    parser.add_argument("--no-plots", action="store_true")
    args = parser.parse_args(argv)

    args.out.mkdir(parents=True, exist_ok=True)
    args.raw.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {"settings": {"mpc": args.mpc, "gait": args.gait, "ismpc": args.ismpc,
                                            "tag": args.tag,
                                            "log_s": [args.log_from, args.log_to],
                                            "run_to_s": args.run_to}, "runs": {}}  # fmt: skip
    wall0 = time.perf_counter()
    total = len(args.cases) * len(args.controllers)
    done = 0
    for case in args.cases:
        logs, outcomes = {}, {}
        for controller in args.controllers:
            done += 1
            print(f"[{done}/{total}] {case.name} {controller} ...", end=" ", flush=True)
            t_run = time.perf_counter()
            log, outcome = run_case(case, controller, mpc=args.mpc, log_from_s=args.log_from,
                                    log_to_s=args.log_to, run_to_s=args.run_to, gait=args.gait,
                                    ismpc=args.ismpc)  # fmt: skip
            logs[controller], outcomes[controller] = log, outcome
            tag = f"_{args.tag}" if args.tag else ""
            np.savez_compressed(args.raw / f"{case.name}_{controller}{tag}.npz", **log)
            summary["runs"][f"{case.name}/{controller}"] = summarise(log, outcome)
            fell = outcome["fell_at_s"]
            result = f"fell at {fell:.2f} s" if fell else f"stands to {outcome['run_to_s']:.1f} s"
            print(f"{result} ({time.perf_counter() - t_run:.0f} s)", flush=True)
        if not args.no_plots:
            tag = f"_{args.tag}" if args.tag else ""
            plot_case(case, logs, outcomes, args.out / f"{case.name}{tag}.png")
        (args.out / "summary.json").write_text(json.dumps(json_safe(summary), indent=1))
    print(f"done in {time.perf_counter() - wall0:.0f} s; {args.out / 'summary.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
