"""Simulation results: arrays, CSV and summary JSON."""
from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..kernel_meta import KernelMeta

#: the per-row arrays a runtime logs into, in the order of the C runtime's modeler_log
LOG_FIELDS = ("t", "x", "z", "y", "lam", "pr", "vr")


def log_arrays(meta: KernelMeta, rows: int) -> dict[str, np.ndarray]:
    """Zeroed log buffers for ``rows`` rows of a model (see LOG_FIELDS)."""
    width = {"x": meta.n_x, "z": meta.n_z, "y": meta.n_y, "lam": meta.n_g}
    return {k: np.zeros((rows, width[k])) if k in width else np.zeros(rows) for k in LOG_FIELDS}


def logged_rows(n_steps: int, log_every: int) -> int:
    """Rows a run of n_steps logs: the initial state, every log_every-th step and the last."""
    return len([k for k in range(n_steps + 1) if k % log_every == 0 or k == n_steps])


@dataclass
class Result:
    """Logged trajectory of one simulation.

    t (n,) [s]; x (n, n_x); z (n, n_z); y (n, n_y) outputs; lam (n, n_g) Lagrange
    multipliers (constraint forces in the units of each equation); position_residual and
    velocity_residual (n,) max |g| and max |G z + g_t| after projection.
    """

    meta: KernelMeta
    t: np.ndarray
    x: np.ndarray
    z: np.ndarray
    y: np.ndarray
    lam: np.ndarray
    position_residual: np.ndarray
    velocity_residual: np.ndarray
    wall_s: float = 0.0
    steps: int = 0
    backend: str = "numpy"
    error: str | None = None
    extra: dict = field(default_factory=dict)

    @classmethod
    def from_log(cls, meta: KernelMeta, arrays: dict, kept: int, wall_s: float, steps: int,
                 backend: str, error: str | None = None) -> "Result":
        """The first ``kept`` rows of log buffers (see log_arrays) as a Result."""
        a = {k: arrays[k][:kept] for k in LOG_FIELDS}
        return cls(meta, a["t"], a["x"], a["z"], a["y"], a["lam"], a["pr"], a["vr"], wall_s,
                   steps, backend, error)

    @property
    def ok(self) -> bool:
        return self.error is None

    def columns(self) -> dict[str, np.ndarray]:
        """Result columns: t, per body BODY.rx ry rz vx vy vz, then the declared outputs."""
        cols = {"t": self.t}
        for b in self.meta.bodies:
            x0, z0 = b.x[0], b.z[0]
            for k, c in enumerate(("rx", "ry", "rz")):
                cols[f"{b.name}.{c}"] = self.x[:, x0 + k]
            for k, c in enumerate(("vx", "vy", "vz")):
                cols[f"{b.name}.{c}"] = self.z[:, z0 + k]
        for k, out in enumerate(self.meta.outputs):
            cols[out.name] = self.y[:, k]
        return cols

    def column(self, name: str) -> np.ndarray:
        cols = self.columns()
        if name not in cols:
            raise KeyError(f"no result column {name!r}; known: {', '.join(cols)}")
        return cols[name]

    def write_csv(self, path: Path) -> None:
        cols = self.columns()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as fh:
            csv.writer(fh).writerow(cols)
            # %.17g reads back as the same double; one format per row runs in C
            rows = np.column_stack([np.asarray(c, dtype=float) for c in cols.values()])
            fmt = ",".join(["%.17g"] * rows.shape[1]) + "\n"
            fh.writelines(fmt % tuple(row) for row in rows.tolist())

    def summary(self) -> dict:
        t_sim = float(self.t[-1] - self.t[0]) if len(self.t) > 1 else 0.0
        out = {
            "model": self.meta.model,
            "backend": self.backend,
            "status": "ok" if self.ok else "failed",
            "error": self.error,
            "steps": int(self.steps),
            "t_end": float(self.t[-1]) if len(self.t) else 0.0,
            "wall_s": float(self.wall_s),
            "rtf": float(self.wall_s / t_sim) if t_sim > 0 else None,
            "max_position_residual": float(np.max(self.position_residual, initial=0.0)),
            "max_velocity_residual": float(np.max(self.velocity_residual, initial=0.0)),
        }
        out.update(self.extra)
        return out

    def write_summary(self, path: Path) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.summary(), indent=2) + "\n")
