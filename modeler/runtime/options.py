"""Options of the shared runtime (the same in the NumPy and the C implementation)."""
from __future__ import annotations

import math
from dataclasses import dataclass

#: t_end / h within this relative distance of a whole number counts as that number of steps
STEP_COUNT_SLACK = 1e-9


@dataclass(frozen=True)
class RuntimeOptions:
    """h [s]: fixed step; t_end [s]: end time. The run takes n_steps steps of exactly h: t_end
        / h rounded up to a whole number (within STEP_COUNT_SLACK of one it is that one), so
        it ends at t_final = n_steps h >= t_end (the summary's t_end reports it).

    projection_weight: the metric of the position corrections, "mass" (W = M, the change
        of least kinetic-energy norm) or "identity" (W = I). The velocity corrections
        always weigh with M (any other metric removes the step's O(h) velocity residual
        along a wrong direction, an O(1) error; docs/method.md §5), so "identity" costs a
        second factorisation per step.
    projection: "simplified" (default, docs/method.md §5) factors the projection matrix
        [W G^T; G 0] once per step (or per refactor_every steps), with G at the predicted
        pose, and reuses it for every position and velocity correction (simplified Newton);
        "newton" refactors it with G at every iterate (quadratic convergence, 3
        factorisations per step with the default iterations).
    projection_iterations: position corrections per step, always all of them (fixed work);
        a step reusing older factors (refactor_every) does one more, and one more velocity
        correction.
    velocity_iterations: velocity corrections per step, always all of them (with
        "simplified" each one shrinks the residual by the relative change of G over the
        position corrections, about 1e-5 to 1e-4 at h = 1 ms on the shipped models, so
        three reach round-off; fast motion needs more, see docs/method.md §5).
    projection_fail_tol [m]: a step whose residual max |g| stays above this after the
        iterations stops the simulation.
    velocity_fail_tol [m/s]: the same for the velocity residual max |G z + g_t| after the
        velocity corrections (rad/s for the rows of angular constraints).
    initial_iterations, initial_tol [m]: Newton on g = 0 for the initial conditions stops
        at max|g| <= initial_tol or after initial_iterations.
    log_every: keep every n-th step in the results (the last step is always kept).
    velocity_constraint: "tangent" (default) imposes G(x_n) z_{n+1} + g_t = 0 in the step,
        the same G as the constraint forces G^T lambda, so they do no work within a step and
        the energy of a conservative model never increases; "linearised" adds the C dx term
        of docs/method.md §4 (G(x_{n+1}) z_{n+1} + g_t linearised at x_n): the velocity constraint
        then holds at the new position, but forces along G(x_n)^T do work of O(h^2) per step
        and the energy of conservative models grows at O(h). Projection follows either way.
    refactor_every: factor the step and projection matrices every n-th step only and reuse
        them in the steps between (1: every step). A reused factorisation is realigned to
        the bodies' present axes (their angular components turned by each body's rotation
        since it was made) and the reusing steps skip K and D (the ``dynamics_f`` kernel;
        the step's h^2 K S Z z takes K and S Z of the factorising step): a W-method, still
        first order, and for the projection a simplified Newton step with an older matrix,
        converging linearly, hence the reusing steps' extra corrections (docs/method.md
        §4-5). Needs projection "simplified", projection_weight "mass" and
        velocity_constraint "tangent".
    order: the method: 1 = linearly implicit Euler (docs/method.md §4, first order), 2 =
        generalized alpha with one Newton correction at the predicted state (§4b, second
        order), the same work per step: one evaluation of the step's kernels, one
        factorisation, one solve, then the same projection. Order 2 takes the tangent
        velocity constraint only (its own step imposes G z_n+1 + g_t = 0 at the
        prediction) and refactor_every=1 (a model's default refactor_every gives way to
        it, a caller's is refused).
    rho_inf: order 2's spectral radius at infinite frequency, in [0, 1]: 1 keeps every
        frequency's amplitude (the trapezoidal rule), smaller values damp the modes that the
        step cannot resolve (omega h >> 1) and leave the resolved ones (docs/method.md §4b).
    """

    h: float = 1e-3
    t_end: float = 1.0
    projection_weight: str = "mass"
    projection: str = "simplified"
    projection_iterations: int = 2
    velocity_iterations: int = 3
    projection_fail_tol: float = 1e-8
    velocity_fail_tol: float = 1e-6
    initial_iterations: int = 50
    initial_tol: float = 1e-12
    log_every: int = 1
    velocity_constraint: str = "tangent"
    static_start: bool = False
    refactor_every: int = 1
    order: int = 1
    rho_inf: float = 0.9

    def check(self) -> None:
        problems = []
        h_ok = _finite_positive(self.h)
        if not h_ok:
            problems.append(f"h: expected a finite positive step [s], got {self.h!r}")
        if not _finite_positive(self.t_end):
            problems.append(f"t_end: expected a finite positive end time [s], got "
                            f"{self.t_end!r}")
        elif h_ok and self.h > self.t_end:
            problems.append(f"h = {self.h!r} s is longer than t_end = {self.t_end!r} s: "
                            "expected h <= t_end (a smaller --h, or a longer --t-end)")
        for name in ("projection_fail_tol", "velocity_fail_tol", "initial_tol"):
            if not _finite_positive(getattr(self, name)):
                problems.append(f"{name}: expected a finite positive tolerance, got "
                                f"{getattr(self, name)!r}")
        for name in ("projection_iterations", "velocity_iterations", "initial_iterations",
                     "log_every"):
            if not isinstance(getattr(self, name), int) or isinstance(getattr(self, name), bool):
                problems.append(f"{name}: expected a whole number, got {getattr(self, name)!r}")
        if self.projection_weight not in ("mass", "identity"):
            problems.append("projection_weight: expected 'mass' or 'identity', got "
                            f"{self.projection_weight!r}")
        if self.projection not in ("simplified", "newton"):
            problems.append("projection: expected 'simplified' or 'newton', got "
                            f"{self.projection!r}")
        if isinstance(self.projection_iterations, int) and self.projection_iterations < 1:
            problems.append(f"projection_iterations: expected >= 1, got "
                            f"{self.projection_iterations!r}")
        if isinstance(self.velocity_iterations, int) and self.velocity_iterations < 1:
            problems.append(f"velocity_iterations: expected >= 1, got "
                            f"{self.velocity_iterations!r}")
        if isinstance(self.initial_iterations, int) and self.initial_iterations < 0:
            problems.append(f"initial_iterations: expected >= 0, got "
                            f"{self.initial_iterations!r}")
        if self.velocity_constraint not in ("tangent", "linearised"):
            problems.append("velocity_constraint: expected 'tangent' or 'linearised', got "
                            f"{self.velocity_constraint!r}")
        if not (isinstance(self.refactor_every, int) and self.refactor_every >= 1):
            problems.append("refactor_every: expected an integer >= 1 (factor the step and "
                            f"projection matrices every n-th step), got {self.refactor_every!r}")
        elif self.refactor_every > 1:
            clash = [f"{name}={got!r}" for name, got, want in (
                ("projection", self.projection, "simplified"),
                ("projection_weight", self.projection_weight, "mass"),
                ("velocity_constraint", self.velocity_constraint, "tangent")) if got != want]
            if clash:
                problems.append(f"refactor_every={self.refactor_every} (reused "
                                "factorisations) needs projection='simplified', "
                                "projection_weight='mass' and velocity_constraint='tangent', "
                                f"got {', '.join(clash)}; use refactor_every=1 with those")
        if self.order not in (1, 2) or isinstance(self.order, bool):
            problems.append(f"order: expected 1 (linearly implicit Euler) or 2 (generalized "
                            f"alpha), got {self.order!r}")
        elif self.order == 2 and isinstance(self.refactor_every, int) \
                and self.refactor_every > 1:
            problems.append(f"order=2 with refactor_every={self.refactor_every}: its one Newton "
                            "correction with a factorisation of an earlier step loses the "
                            "second order at practical steps (measured: docs/method.md "
                            "section 4b); expected refactor_every=1 with order 2")
        elif self.order == 2 and self.velocity_constraint != "tangent":
            problems.append("order=2 imposes the velocity constraint at the predicted state: "
                            "expected velocity_constraint='tangent', got "
                            f"{self.velocity_constraint!r}")
        try:
            rho_ok = math.isfinite(self.rho_inf) and 0.0 <= self.rho_inf <= 1.0
        except TypeError:
            rho_ok = False
        if not rho_ok:
            problems.append(f"rho_inf: expected a spectral radius in [0, 1], got "
                            f"{self.rho_inf!r}")
        if isinstance(self.log_every, int) and self.log_every < 1:
            problems.append(f"log_every: expected >= 1, got {self.log_every!r}")
        if problems:
            raise ValueError("invalid runtime options: " + "; ".join(problems))

    @property
    def n_steps(self) -> int:
        """Steps of the run (see the class docstring): at least 1, 64-bit in the C runtime."""
        k = self.t_end / self.h
        whole = round(k)
        if abs(k - whole) <= STEP_COUNT_SLACK * max(1.0, k):
            return max(1, int(whole))
        return max(1, math.ceil(k))

    @property
    def t_final(self) -> float:
        """End time of the run [s]: n_steps h."""
        return self.n_steps * self.h


def _finite_positive(value) -> bool:
    try:
        return math.isfinite(value) and value > 0
    except TypeError:
        return False
