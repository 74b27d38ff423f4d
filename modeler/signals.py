"""Time signals for inputs and driven elements.

Each function works on floats and on CasADi symbols, so one definition serves derivation
(symbolic, differentiated for ``du``) and plotting. ``t`` is time [s].
"""
from __future__ import annotations

import casadi as ca


def sin(x):
    return ca.sin(x)


def cos(x):
    return ca.cos(x)


def clip(x, lo, hi):
    return ca.fmin(ca.fmax(x, lo), hi)


def step(t, t0: float, height: float = 1.0):
    """0 before ``t0``, ``height`` after (discontinuous)."""
    return ca.if_else(t >= t0, height, 0.0)


def ramp(t, t0: float, t1: float, height: float = 1.0):
    """0 before t0, linear to ``height`` at t1, then constant."""
    return height * clip((t - t0) / (t1 - t0), 0.0, 1.0)


def smooth_step(t, t0: float, t1: float, height: float = 1.0):
    """C1 cubic transition from 0 at t0 to ``height`` at t1."""
    s = clip((t - t0) / (t1 - t0), 0.0, 1.0)
    return height * s * s * (3.0 - 2.0 * s)


def sine(t, amplitude: float, frequency_hz: float, phase: float = 0.0, t0: float = 0.0):
    """amplitude * sin(2 pi f (t - t0) + phase) for t >= t0, else 0."""
    return ca.if_else(t >= t0, amplitude * ca.sin(2 * ca.pi * frequency_hz * (t - t0) + phase), 0.0)


def piecewise_linear(t, times, values):
    """Linear interpolation through (times[k], values[k]); constant outside."""
    times = [float(v) for v in times]
    values = [float(v) for v in values]
    out = values[0]
    for k in range(len(times) - 1):
        slope = (values[k + 1] - values[k]) / (times[k + 1] - times[k])
        out = out + slope * (clip(t, times[k], times[k + 1]) - times[k])
    return out
