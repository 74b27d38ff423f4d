"""Simulation results: arrays, their channels (:mod:`.channels`), results files and the
summary JSON."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..kernel_meta import KernelMeta
from .rows import LOG_FIELDS, csv_columns, log_arrays, logged_rows

__all__ = ["LOG_FIELDS", "Result", "log_arrays", "logged_rows"]


@dataclass
class Result:
    """Logged trajectory of one simulation.

    t (n,) [s]; x (n, n_x); z (n, n_z); y (n, n_y) outputs; lam (n, n_g) Lagrange
    multipliers of the step into each row (constraint forces in the units of each
    equation; 0 in the initial row); position_residual and velocity_residual (n,) max |g|
    and max |G z + g_t| after projection; u, du (n, n_u) the inputs (signals, controller
    outputs and states) and their rates the row's outputs were evaluated with.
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
    interrupted: bool = False
    u: np.ndarray | None = None
    du: np.ndarray | None = None
    #: the :class:`~.channels.ChannelSet` of :meth:`table` (None: the default channels)
    channel_set: object = None
    _table: object = field(default=None, repr=False)

    @classmethod
    def from_log(cls, meta: KernelMeta, arrays: dict, kept: int, wall_s: float, steps: int,
                 backend: str, error: str | None = None) -> "Result":
        """The first ``kept`` rows of log buffers (see log_arrays) as a Result."""
        a = {k: arrays[k][:kept] for k in LOG_FIELDS}
        return cls(meta, a["t"], a["x"], a["z"], a["y"], a["lam"], a["pr"], a["vr"], wall_s,
                   steps, backend, error, u=a["u"], du=a["du"])

    @property
    def ok(self) -> bool:
        return self.error is None

    @property
    def status(self) -> str:
        """One of ok, failed or interrupted (by a signal; the rows up to then are kept)."""
        return "interrupted" if self.interrupted else ("ok" if self.ok else "failed")

    def columns(self) -> dict[str, np.ndarray]:
        """Result columns: t, per body BODY.rx ry rz vx vy vz, then the declared outputs
        (the results file's, :func:`~modeler.runtime.rows.csv_columns`)."""
        fields = {"t": self.t, "x": self.x, "z": self.z, "y": self.y}
        return {name: fields[f] if i is None else fields[f][:, i]
                for name, f, i in csv_columns(self.meta)}

    def column(self, name: str) -> np.ndarray:
        """One column by name: a default column, else a channel of :meth:`table`."""
        cols = self.columns()
        if name in cols:
            return cols[name]
        return self.table().column(name)

    def rows(self) -> dict[str, np.ndarray]:
        """The logged row arrays (see LOG_FIELDS) of the rows kept."""
        n = len(self.t)
        u = self.u if self.u is not None else np.zeros((n, self.meta.n_u))
        du = self.du if self.du is not None else np.zeros((n, self.meta.n_u))
        return {"t": self.t, "x": self.x, "z": self.z, "y": self.y, "lam": self.lam,
                "pr": self.position_residual, "vr": self.velocity_residual, "u": u, "du": du}

    def table(self, metadata: dict | None = None):
        """Every channel of ``channel_set`` (default: the default ones) over the rows kept,
        as a :class:`~.formats.ResultTable` (computed once) with ``metadata`` (default:
        the summary)."""
        from .channels import ChannelSet
        from .formats import ResultTable

        if self._table is None:
            cs = self.channel_set if self.channel_set is not None else ChannelSet(self.meta)
            cs.reset()
            block = cs.evaluate(self.rows(), len(self.t))
            self._table = ResultTable({n: block[:, k] for k, n in enumerate(cs.names)},
                                      cs.units, cs.frames)
            cs.reset()
        self._table.metadata = dict(metadata) if metadata is not None else {
            "summary": self.summary()}
        return self._table

    @property
    def units(self) -> dict[str, str]:
        """Column name -> unit of every channel of :meth:`table`."""
        from .channels import ChannelSet

        cs = self.channel_set if self.channel_set is not None else ChannelSet(self.meta)
        return cs.units

    def to_pandas(self):
        """The channels of :meth:`table` as a pandas DataFrame (units in ``attrs``)."""
        return self.table().to_pandas()

    def write(self, path: Path, metadata: dict | None = None) -> Path:
        """The channels to a results file, its format by the suffix (.csv with the units
        in ``<stem>.units.json``, or .parquet; :mod:`.formats`)."""
        from .formats import format_of, write_table

        path = Path(path)
        format_of(path, "results file")
        path.parent.mkdir(parents=True, exist_ok=True)
        return write_table(self.table(metadata), path)

    def write_csv(self, path: Path) -> None:
        """The channels to a CSV file (and its units JSON): :meth:`write`."""
        path = Path(path)
        if path.suffix.lower() != ".csv":
            raise ValueError(f"write_csv {path}: expected a file ending in .csv")
        self.write(path)

    def summary(self) -> dict:
        """The run's figures; a key with a dimension ends in its unit (``t_end_s``,
        ``wall_s``, ``max_position_residual_m``, ``max_velocity_residual_m_s``), then
        :attr:`extra` (the CLI's and the model's ``summarize`` figures, likewise)."""
        t_sim = float(self.t[-1] - self.t[0]) if len(self.t) > 1 else 0.0
        out = {
            "model": self.meta.model,
            "backend": self.backend,
            "status": self.status,
            "error": self.error,
            "steps": int(self.steps),
            "t_end_s": float(self.t[-1]) if len(self.t) else 0.0,
            "wall_s": float(self.wall_s),
            "rtf": float(self.wall_s / t_sim) if t_sim > 0 else None,
            "max_position_residual_m": float(np.max(self.position_residual, initial=0.0)),
            "max_velocity_residual_m_s": float(np.max(self.velocity_residual, initial=0.0)),
        }
        out.update(self.extra)
        return out

    def write_summary(self, path: Path) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.summary(), indent=2) + "\n")
