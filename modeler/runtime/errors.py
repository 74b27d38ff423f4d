"""Errors of the simulation runtime."""
from __future__ import annotations


class SimulationError(RuntimeError):
    """A simulation stopped: where (time, step) and why. ``result`` holds what was computed
    up to the last good step."""

    def __init__(self, cause: str, t: float | None = None, step: int | None = None,
                 result=None):
        self.cause, self.t, self.step, self.result = cause, t, step, result
        where = "" if t is None else f" at t = {t:.6g} s (step {step})"
        super().__init__(f"simulation stopped{where}: {cause}")


class StepBreakdown(SimulationError):
    """A step's matrix was singular or its solution or state NaN or inf: often an element
    whose value went non-finite (the CLI then names the elements, modeler.audit.nonfinite)."""


class InitialConditionError(SimulationError):
    """Consistent initial conditions could not be found (redundant or inconsistent
    constraints at the initial pose); the message names the elements involved."""


class Interrupted(SimulationError):
    """The run was stopped by a signal (SIGINT: Ctrl-C, or SIGTERM) at a step boundary.
    ``result`` holds every step done; ``exit_code`` is the shell's for that signal
    (130 for SIGINT, 143 for SIGTERM)."""

    def __init__(self, signal_name: str, t: float | None = None, step: int | None = None,
                 result=None):
        self.signal_name = signal_name
        self.exit_code = 143 if signal_name == "SIGTERM" else 130
        super().__init__(f"interrupted by {signal_name}", t, step, result)
