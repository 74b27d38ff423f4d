"""Manoeuvre figures and plots of a Camry simulation (used by ``modeler simulate``).

The CLI calls :func:`summarize` and :func:`plot` of a model folder's ``report.py`` when it
has one. Figures (summary JSON; every key with a dimension ends in its unit):
``speed_error_km_h`` (straight), ``cones_hit`` and ``min_cone_clearance_m`` (dlc),
``yaw_rate_gain_1_s`` (steady yaw rate per steering-wheel angle, deg/s per deg) and
``yaw_rate_response_time_s`` (step_steer, ISO 7401: from 50 % of the steering input to
90 % of the steady yaw rate), ``understeer_gradient_deg_per_g`` and
``roll_gradient_deg_per_g`` (circle, ISO 4138 constant steering-wheel angle: the slopes of
-L kappa, in road-wheel degrees, and of the roll angle against the lateral acceleration in
g, fitted over the quasi-steady phase's linear range), plus
``max_lateral_acceleration_m_s2``, ``max_roll_deg`` and ``max_yaw_rate_deg_s`` for every
manoeuvre.

Plots: ``trajectory.png`` (the car-body CoG path, at equal scale where it turns; the
double lane change stretched across, with the factor named), ``signals.png`` (vehicle
signals), ``wheels.png`` (per corner, one colour each), ``circle.png`` (circle: the
gradients' fits) and ``elastic.png`` (the car body's elastic coordinates with their mode
frequencies). Figures are drawn with :mod:`modeler.plots` (no global matplotlib backend).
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

from modeler import plots  # noqa: E402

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
            "circle_lateral_acceleration_range_m_s2": [float(np.min(a_y[fit])),
                                                       float(np.max(a_y[fit]))],
            "circle_fit_samples": int(np.count_nonzero(fit)),
            # (slope [rad per m/s^2], intercept [rad]) of L kappa and of the roll angle
            "circle_fit_lines_rad": {"l_kappa": k_slope.tolist(), "roll": r_slope.tolist()}}


def summarize(result, maneuver: str) -> dict:
    out = {"maneuver": maneuver}
    if len(result.t) < 3:
        return out
    a_y = lateral_acceleration(result)
    out["max_lateral_acceleration_m_s2"] = float(np.max(np.abs(a_y)))
    out["max_roll_deg"] = float(np.degrees(np.max(np.abs(_col(result, "roll")))))
    out["max_yaw_rate_deg_s"] = float(np.degrees(np.max(np.abs(_col(result, "yaw_rate")))))
    t, v = result.t, _col(result, "speed")
    v_ref = mv.MANEUVERS[maneuver].speed_kmh * mv.KMH
    if maneuver == "straight":
        late = t >= SETTLE_TIME
        out["speed_error_km_h"] = (float(np.max(np.abs(v[late] - v_ref)) * 3.6)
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
        out["steady_lateral_acceleration_m_s2"] = float(np.mean(a_y[steady]))
        out["steady_yaw_rate_deg_s"] = float(np.degrees(r_ss))
        out["yaw_rate_gain_1_s"] = r_ss / d_ss if d_ss else None   # rad/s per rad
        t50 = t[np.argmax(np.abs(delta) >= 0.5 * abs(d_ss))]
        t90 = t[np.argmax(np.abs(r) >= 0.9 * abs(r_ss))]
        out["yaw_rate_response_time_s"] = float(t90 - t50)
    if maneuver == "circle":
        out.update(circle_gradients(result))
    return out


def plot(result, maneuver: str, out_dir: Path) -> list[Path]:
    out_dir = Path(out_dir)
    paths = [plots.save(trajectory_figure(result, maneuver), out_dir / "trajectory.png"),
             _plot_signals(result, maneuver, out_dir / "signals.png"),
             _plot_wheels(result, maneuver, out_dir / "wheels.png")]
    if maneuver == "circle":
        paths.append(_plot_circle(result, out_dir / "circle.png"))
    if any(n.startswith("car_body.q") for n in result.meta.x_names):
        paths += _plot_elastic(result, maneuver, out_dir / "elastic.png")
    return paths


def _nice(value: float) -> float:
    """The largest of 1, 2, 5 times a power of ten not above ``value`` (>= 1)."""
    if value <= 1.0:
        return 1.0
    power = 10.0 ** np.floor(np.log10(value))
    return float(max(m * power for m in (1.0, 2.0, 5.0) if m * power <= value))


def trajectory_figure(result, maneuver: str):
    """The car-body CoG path: at equal scale where it turns; a path that hardly leaves a
    line (the double lane change) is stretched across by a named round factor."""
    x, y = _col(result, "car_body.rx"), _col(result, "car_body.ry")
    span_x, span_y = max(float(np.ptp(x)), 1.0), float(np.ptp(y))
    stretch = 1.0 if span_y >= 0.15 * span_x else _nice(0.25 * span_x / max(span_y, 0.5))
    # the height the drawn path needs at a 10 in width (within 4.2 to 8 in)
    fig = plots.figure(10.0, min(8.0, max(4.2, 1.4 + 8.6 * stretch * span_y / span_x)))
    ax = fig.subplots()
    ax.plot(x, y, color="tab:blue", lw=1.5, label="car-body CoG path")
    ax.plot(x[0], y[0], "o", color="tab:blue", ms=4, label="start")
    if maneuver == "dlc":
        xs = np.linspace(x.min(), max(x.max(), mv.dlc_gates(1.82)[-1][1]), 600)
        ax.plot(xs, [float(mv.dlc_path(v)) for v in xs], "k--", lw=0.8, label="reference path")
        for x0, x1, yc, w in mv.dlc_gates(vd.VEHICLE_WIDTH):
            for edge in (yc - w / 2, yc + w / 2):
                ax.plot([x0, x1], [edge, edge], color="tab:orange", lw=1.5)
        cones = np.array(mv.dlc_cones(vd.VEHICLE_WIDTH))
        ax.plot(cones[:, 0], cones[:, 1], "^", color="tab:orange", label="cones")
    ax.set_aspect(stretch, adjustable="datalim")
    scale = "equal scale" if stretch == 1.0 else f"y stretched x{stretch:g} against x"
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"camry2012 {maneuver}: trajectory ({scale})")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="best")
    fig.tight_layout()
    return fig


def _plot_signals(result, maneuver: str, path: Path) -> Path:
    t = result.t
    panels = [
        ("lateral acceleration a_y [m/s²]", lateral_acceleration(result)),
        ("yaw rate [deg/s]", np.degrees(_col(result, "yaw_rate"))),
        ("roll angle [deg]", np.degrees(_col(result, "roll"))),
        ("steering-wheel angle [deg]", np.degrees(_col(result, "steering_wheel_angle"))),
        ("speed [km/h]", 3.6 * _col(result, "speed")),
        ("drive torque, front axle [N m]", _col(result, "drive_torque")),
    ]
    fig, axes = plots.grid(len(panels), f"camry2012 {maneuver}: vehicle "
                                         f"({result.backend} runtime)")
    for ax, (name, values) in zip(axes, panels):
        plots.draw_lines(ax, t, [(name, values)], name)
        ax.set_title(TITLES.get(name, name.split(" [")[0]), fontsize="small")
    return plots.save(fig, path)


TITLES = {"roll angle [deg]": "roll angle (right side down > 0)",
          "yaw rate [deg/s]": "yaw rate (to the left > 0)"}
#: one colour per corner, the same on every panel
CORNERS = ("fl", "fr", "rl", "rr")


def _plot_wheels(result, maneuver: str, path: Path) -> Path:
    t = result.t
    panels = [("tire vertical force Fz [N]", "tire_Fz_{}", 1.0),
              ("tire lateral force Fy [N]", "tire_Fy_{}", 1.0),
              ("tire longitudinal force Fx [N]", "tire_Fx_{}", 1.0),
              ("strut force [N]", "strut_force_{}", 1.0),
              ("road-wheel angle [deg]", "road_wheel_angle_{}", 180.0 / np.pi)]
    palette = plots.colours(len(CORNERS))
    fig, axes = plots.grid(len(panels), f"camry2012 {maneuver}: wheels and suspension")
    for ax, (name, column, factor) in zip(axes, panels):
        lines = [(c, factor * _col(result, column.format(c))) for c in CORNERS]
        plots.draw_lines(ax, t, lines, name, palette, legend=False)
        ax.set_title(name.split(" [")[0], fontsize="small")
    plots.figure_legend(fig, axes[0])
    return plots.save(fig, path)


def _plot_elastic(result, maneuver: str, path: Path) -> list[Path]:
    """The car body's elastic coordinates, each labelled with its mode frequency (the
    SID's modal coordinates: sqrt(Ke_kk / Me_kk) / 2 pi)."""
    from modeler.flex import load_sid
    from modeler.flex.report import coordinate_frequencies_hz

    import body_fe

    names = result.meta.x_names
    idx = [i for i, n in enumerate(names) if n.startswith("car_body.q")]
    sid = load_sid(body_fe.SID_FILE)
    freq = coordinate_frequencies_hz(sid) if sid.nq == len(idx) else None
    panels = plots.elastic_panels(result.x[:, idx], freq, "kg^0.5 m")
    return plots.write_pages(result.t, panels, path, f"camry2012 {maneuver}: car-body "
                             f"elastic coordinates ({len(idx)} modes)")


def _plot_circle(result, path: Path) -> Path:
    """The steady-state circle: L kappa and roll against a_y, with the fitted lines."""
    steady, a_y, l_kappa, roll = _circle_signals(result)
    fig = plots.figure(11.0, 4.4)
    axes = fig.subplots(1, 2)
    grads = circle_gradients(result)
    lines = grads.get("circle_fit_lines_rad", {})
    for ax, (name, values, key) in zip(axes, [
            ("L κ (Ackermann angle) [deg]", np.degrees(l_kappa), "l_kappa"),
            ("roll angle [deg]", np.degrees(roll), "roll")]):
        ax.plot(a_y[steady], values[steady], color="tab:blue", lw=0.8,
                label="quasi-steady run")
        if key in lines:
            lo, hi = mv.CIRCLE_FIT_AY
            xs = np.array([lo, hi])
            ax.plot(xs, np.degrees(np.polyval(lines[key], xs)), "k--", lw=1.2,
                    label=f"fit over {lo}-{hi} m/s²")
        ax.set_xlabel("lateral acceleration a_y [m/s²]")
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    if grads:
        axes[0].set_title(f"understeer gradient {grads['understeer_gradient_deg_per_g']:.2f} "
                          "deg/g", fontsize="medium")
        axes[1].set_title(f"roll gradient {grads['roll_gradient_deg_per_g']:.2f} deg/g",
                          fontsize="medium")
    fig.suptitle("camry2012 circle: steady-state circular driving (constant steering-wheel "
                 "angle)")
    fig.tight_layout()
    return plots.save(fig, path)
