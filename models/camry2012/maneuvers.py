"""Manoeuvres of the Camry: reference speed, path and steering, written with
:mod:`modeler.signals` so they are generated into the kernels.

ISO 3888-1 double lane change, convention used here: section lengths 15 / 30 / 25 / 25 / 15
/ 15 m from the entry gate at x = X0; lane 1 and lane 3 centred on y = 0, lane 2 centred on
y = +3.5 m (to the left; the centre-line offset is 3.5 m); widths 1.1 b + 0.25,
1.2 b + 0.25 and 1.3 b + 0.25 with b the vehicle width.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from modeler.signals import clip

KMH = 1 / 3.6
DLC_SECTIONS = (15.0, 30.0, 25.0, 25.0, 15.0, 15.0)   # [m]
DLC_OFFSET = 3.5                                      # [m] lane 2 centre line
DLC_START = 20.0                                      # [m] entry gate ahead of the start


@dataclass(frozen=True)
class Maneuver:
    name: str
    speed_kmh: float
    duration: float            # [s] suggested simulation time
    description: str


MANEUVERS = {
    "straight": Maneuver("straight", 80.0, 8.0, "straight run at 80 km/h, speed control only"),
    "dlc": Maneuver("dlc", 80.0, 8.0, "ISO 3888-1 double lane change at 80 km/h"),
    "step_steer": Maneuver("step_steer", 80.0, 6.0,
                           "step steer at 80 km/h to about 4 m/s^2 lateral acceleration"),
    "circle": Maneuver("circle", 80.0, 48.0,
                       "steady-state circular driving (ISO 4138, constant steering-wheel "
                       "angle): the speed falls slowly from 80 to 20 km/h"),
}

# steady-state circle (ISO 4138 constant steering-wheel angle method), times [s]
CIRCLE_STEER = (1.0, 2.0)      # the rack ramps to its held value in this interval
CIRCLE_SLOWDOWN = 4.0          # the target speed starts to fall here
CIRCLE_FIT_AY = (1.0, 3.0)     # [m/s^2] the linear range the gradients are fitted over


def dlc_gates(width: float) -> list[tuple[float, float, float, float]]:
    """(x_start, x_end, y_centre, lane_width) of the three lanes [m]."""
    s = DLC_SECTIONS
    x = [DLC_START]
    for length in s:
        x.append(x[-1] + length)
    return [(x[0], x[1], 0.0, 1.1 * width + 0.25),
            (x[2], x[3], DLC_OFFSET, 1.2 * width + 0.25),
            (x[4], x[5], 0.0, 1.3 * width + 0.25)]


def dlc_cones(width: float) -> list[tuple[float, float]]:
    """Cone positions (x, y) [m]: both lane edges at the start, middle and end of each lane."""
    cones = []
    for x0, x1, yc, w in dlc_gates(width):
        for x in (x0, 0.5 * (x0 + x1), x1):
            cones += [(x, yc - 0.5 * w), (x, yc + 0.5 * w)]
    return cones


def _blend(x, x0, x1):
    """0 before x0, 1 after x1, cosine in between (C1)."""
    s = clip((x - x0) / (x1 - x0), 0.0, 1.0)
    return 0.5 - 0.5 * ca.cos(ca.pi * s)


def dlc_path(x):
    """Reference lateral position y_ref(x) [m] through the centres of the three lanes."""
    gates = dlc_gates(1.0)
    (_, a1, _, _), (b0, b1, _, _), (c0, _, _, _) = gates
    return DLC_OFFSET * (_blend(x, a1, b0) - _blend(x, b1, c0))
