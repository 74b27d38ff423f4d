"""Manoeuvre figures and plots of a Camry simulation (used by ``modeler simulate``).

The CLI calls :func:`summarize` and :func:`plot` of a model folder's ``report.py`` when it
has one. Figures (summary JSON): ``speed_error_kmh`` (straight), ``cones_hit`` and
``min_cone_clearance_m`` (dlc), ``yaw_rate_gain`` [1/s per rad of steering-wheel angle] and
``yaw_rate_response_time_s`` (step_steer, ISO 7401: from 50 % of the steering input to 90 %
of the steady yaw rate), ``understeer_gradient_deg_per_g`` and ``roll_gradient_deg_per_g``
(circle, ISO 4138 constant steering-wheel angle: the slopes of -L kappa, in road-wheel
degrees, and of the roll angle against the lateral acceleration in g, fitted over the
quasi-steady phase's linear range), plus ``max_lateral_acceleration`` for every manoeuvre.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

import maneuvers as mv  # noqa: E402
import vehicle_data as vd  # noqa: E402

SETTLE_TIME = 3.0   # [s] the speed controller has settled after this (straight run)


def _col(result, name):
    return result.column(name)


def lateral_acceleration(result) -> np.ndarray:
    """Acceleration of the car-body CoG along the heading's left axis [m/s^2]."""
    t = result.t
    ax = np.gradient(_col(result, "car_body.vx"), t)
    ay = np.gradient(_col(result, "car_body.vy"), t)
    psi = _col(result, "yaw")
    return -np.sin(psi) * ax + np.cos(psi) * ay


def footprint_clearance(x, y, psi, cone) -> float:
    """Distance [m] from a cone to the car's rectangular footprint (0 if inside)."""
    dx, dy = cone[0] - x, cone[1] - y
    along = np.cos(psi) * dx + np.sin(psi) * dy
    across = -np.sin(psi) * dx + np.cos(psi) * dy
    centre = vd.FRONT_OVERHANG - 0.5 * vd.VEHICLE_LENGTH      # footprint centre ahead of CoG
    ex = np.maximum(np.abs(along - centre) - 0.5 * vd.VEHICLE_LENGTH, 0.0)
    ey = np.maximum(np.abs(across) - 0.5 * vd.VEHICLE_WIDTH, 0.0)
    return np.hypot(ex, ey)


def _circle_signals(result):
    """(quasi-steady mask, a_y [m/s^2], L kappa [rad], roll [rad]) of a circle run: kappa =
    yaw rate / speed the path curvature, L the wheelbase; quasi-steady from a second after
    the target speed starts to fall."""
    steady = result.t >= mv.CIRCLE_SLOWDOWN + 1.0
    l_kappa = vd.wheelbase() * _col(result, "yaw_rate") / _col(result, "speed")
    return steady, lateral_acceleration(result), l_kappa, _col(result, "roll")


def circle_gradients(result) -> dict:
    """The steady-state circle's gradients: with the steering held, L kappa = delta - K a_y
    (K the understeer gradient), so K = -d(L kappa)/d(a_y); the roll gradient is
    d(roll)/d(a_y). Least-squares lines over the quasi-steady samples with a_y in
    CIRCLE_FIT_AY; in degrees per g (road-wheel degrees for K)."""
    steady, a_y, l_kappa, roll = _circle_signals(result)
    lo, hi = mv.CIRCLE_FIT_AY
    fit = steady & (a_y >= lo) & (a_y <= hi)
    if np.count_nonzero(fit) < 100:
        return {}
    g_deg = vd.G * 180.0 / np.pi
    k_slope = np.polyfit(a_y[fit], l_kappa[fit], 1)
    r_slope = np.polyfit(a_y[fit], roll[fit], 1)
    return {"understeer_gradient_deg_per_g": float(-k_slope[0] * g_deg),
            "roll_gradient_deg_per_g": float(r_slope[0] * g_deg),
            "circle_lateral_acceleration_range": [float(np.min(a_y[fit])),
                                                  float(np.max(a_y[fit]))],
            "circle_fit_samples": int(np.count_nonzero(fit)),
            "circle_fit_lines": {"l_kappa": k_slope.tolist(), "roll": r_slope.tolist()}}


def summarize(result, maneuver: str) -> dict:
    out = {"maneuver": maneuver}
    if len(result.t) < 3:
        return out
    a_y = lateral_acceleration(result)
    out["max_lateral_acceleration"] = float(np.max(np.abs(a_y)))
    t, v = result.t, _col(result, "speed")
    v_ref = mv.MANEUVERS[maneuver].speed_kmh * mv.KMH
    if maneuver == "straight":
        late = t >= SETTLE_TIME
        out["speed_error_kmh"] = (float(np.max(np.abs(v[late] - v_ref)) * 3.6)
                                  if np.any(late) else None)
    if maneuver == "dlc":
        x, y, psi = _col(result, "car_body.rx"), _col(result, "car_body.ry"), _col(result, "yaw")
        clearance = [float(np.min(footprint_clearance(x, y, psi, c)))
                     for c in mv.dlc_cones(vd.VEHICLE_WIDTH)]
        out["cones_hit"] = int(sum(c <= 0.0 for c in clearance))
        out["min_cone_clearance_m"] = float(min(clearance))
        margins = []
        for x0, x1, yc, w in mv.dlc_gates(vd.VEHICLE_WIDTH):
            inside = (x >= x0) & (x <= x1)
            if np.any(inside):   # lane half-width minus CoG offset and half the car width
                margins.append(float(np.min(0.5 * w - np.abs(y[inside] - yc)
                                            - 0.5 * vd.VEHICLE_WIDTH)))
        out["completed_course"] = bool(x[-1] >= mv.dlc_gates(vd.VEHICLE_WIDTH)[-1][1])
        out["min_lane_margin_m"] = min(margins) if len(margins) == 3 else None
        out["passed"] = bool(out["cones_hit"] == 0 and out["completed_course"]
                             and out["min_lane_margin_m"] is not None
                             and out["min_lane_margin_m"] >= 0.0)
    if maneuver == "step_steer":
        delta = _col(result, "steering_wheel_angle")
        r = _col(result, "yaw_rate")
        steady = t >= t[-1] - 1.0
        r_ss, d_ss = float(np.mean(r[steady])), float(np.mean(delta[steady]))
        out["steady_lateral_acceleration"] = float(np.mean(a_y[steady]))
        out["steady_yaw_rate"] = r_ss
        out["yaw_rate_gain"] = r_ss / d_ss if d_ss else None
        t50 = t[np.argmax(np.abs(delta) >= 0.5 * abs(d_ss))]
        t90 = t[np.argmax(np.abs(r) >= 0.9 * abs(r_ss))]
        out["yaw_rate_response_time_s"] = float(t90 - t50)
    if maneuver == "circle":
        out.update(circle_gradients(result))
    return out


def plot(result, maneuver: str, out_dir: Path) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    t = result.t
    paths = []
    corners = ("fl", "fr", "rl", "rr")

    fig, ax = plt.subplots(figsize=(10, 3.6))
    x, y = _col(result, "car_body.rx"), _col(result, "car_body.ry")
    ax.plot(x, y, label="car-body CoG path")
    if maneuver == "dlc":
        xs = np.linspace(x.min(), max(x.max(), mv.dlc_gates(1.82)[-1][1]), 600)
        ax.plot(xs, [float(mv.dlc_path(v)) for v in xs], "k--", lw=0.8, label="reference path")
        for x0, x1, yc, w in mv.dlc_gates(vd.VEHICLE_WIDTH):
            for edge in (yc - w / 2, yc + w / 2):
                ax.plot([x0, x1], [edge, edge], color="tab:orange", lw=1.5)
        cones = np.array(mv.dlc_cones(vd.VEHICLE_WIDTH))
        ax.plot(cones[:, 0], cones[:, 1], "^", color="tab:orange", label="cones")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"camry2012 {maneuver}: trajectory")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    paths.append(out_dir / "trajectory.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    panels = [
        ("lateral acceleration [m/s²]", [("a_y", lateral_acceleration(result))]),
        ("yaw rate [deg/s]", [("yaw rate", np.degrees(_col(result, "yaw_rate")))]),
        ("roll angle [deg]", [("roll", np.degrees(_col(result, "roll")))]),
        ("steering-wheel angle [deg]", [("steering", np.degrees(_col(result, "steering_wheel_angle")))]),
        ("speed [km/h]", [("speed", 3.6 * _col(result, "speed"))]),
        ("drive torque [N m]", [("front axle", _col(result, "drive_torque"))]),
        ("strut force [N]", [(c, _col(result, f"strut_force_{c}")) for c in corners]),
        ("tire vertical force [N]", [(c, _col(result, f"tire_Fz_{c}")) for c in corners]),
        ("tire lateral force [N]", [(c, _col(result, f"tire_Fy_{c}")) for c in corners]),
    ]
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.0 * len(panels)), sharex=True)
    for ax, (label, lines) in zip(axes, panels):
        for name, values in lines:
            ax.plot(t, values, label=name)
        ax.set_ylabel(label, fontsize="small")
        ax.grid(True, alpha=0.3)
        if len(lines) > 1:
            ax.legend(fontsize="x-small", ncol=4, loc="upper right")
    axes[-1].set_xlabel("time t [s]")
    fig.suptitle(f"camry2012 {maneuver} ({result.backend} runtime)")
    fig.tight_layout(rect=(0, 0, 1, 0.985))  # room for the title above the first panel
    paths.append(out_dir / "signals.png")
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)

    if maneuver == "circle":
        paths.append(_plot_circle(result, out_dir, plt))

    names = result.meta.x_names
    q_idx = [i for i, n in enumerate(names) if n.startswith("car_body.q")]
    if q_idx:
        fig, ax = plt.subplots(figsize=(9, 3.6))
        for i in q_idx[:12]:
            ax.plot(t, result.x[:, i], lw=0.8, label=names[i].split(".")[1])
        ax.set_xlabel("time t [s]")
        ax.set_ylabel("elastic coordinate [kg^0.5 m]")
        ax.set_title(f"car body: elastic coordinates (first 12 of {len(q_idx)})")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="x-small", ncol=6)
        fig.tight_layout()
        paths.append(out_dir / "elastic.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths


def _plot_circle(result, out_dir: Path, plt) -> Path:
    """The steady-state circle: L kappa and roll against a_y, with the fitted lines."""
    steady, a_y, l_kappa, roll = _circle_signals(result)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    grads = circle_gradients(result)
    lines = grads.get("circle_fit_lines", {})
    for ax, (label, values, key) in zip(axes, [
            ("L κ (Ackermann angle) [deg]", np.degrees(l_kappa), "l_kappa"),
            ("roll angle [deg]", np.degrees(roll), "roll")]):
        ax.plot(a_y[steady], values[steady], lw=0.8, label="quasi-steady run")
        if key in lines:
            lo, hi = mv.CIRCLE_FIT_AY
            xs = np.array([lo, hi])
            ax.plot(xs, np.degrees(np.polyval(lines[key], xs)), "k--", lw=1.2,
                    label=f"fit over {lo}-{hi} m/s²")
        ax.set_xlabel("lateral acceleration a_y [m/s²]")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    if grads:
        axes[0].set_title(f"understeer gradient {grads['understeer_gradient_deg_per_g']:.2f} deg/g",
                          fontsize="medium")
        axes[1].set_title(f"roll gradient {grads['roll_gradient_deg_per_g']:.2f} deg/g",
                          fontsize="medium")
    fig.suptitle("camry2012 circle: steady-state circular driving (constant steering-wheel angle)")
    fig.tight_layout()
    path = out_dir / "circle.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
