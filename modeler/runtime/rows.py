"""Where a run's logged rows go: kept in memory, streamed to a results file, or both.

Both runtimes log in chunks of rows (the C runtime per ``modeler_run`` call, the NumPy
one every few steps) and hand each chunk to a :class:`RowLog`: :class:`MemoryLog` keeps
all rows for the :class:`~modeler.runtime.results.Result`; :class:`StreamLog` writes every
row to a results file (CSV or Parquet, :mod:`.formats`) as it comes (a writer thread
computes its channels and writes them while the C runtime computes the next chunk; a CSV
is flushed after each chunk, so a killed run leaves every row written up to its last
flush) and keeps only every ``keep_every``-th row in memory, so that memory does not grow
with the simulated time.
"""
from __future__ import annotations

import queue
import threading
from pathlib import Path

import numpy as np

from ..kernel_meta import KernelMeta

#: the per-row arrays a runtime logs into, in the order of the C runtime's modeler_log:
#: u and du are the inputs the row's outputs were evaluated with (signals, controller
#: outputs and states), so every channel of :mod:`.channels` is a function of one row
LOG_FIELDS = ("t", "x", "z", "y", "lam", "pr", "vr", "u", "du")


#: the fields with a row of values per logged step (the others: one value per step)
MATRIX_FIELDS = ("x", "z", "y", "lam", "u", "du")


def row_widths(meta: KernelMeta) -> dict[str, int]:
    """Values per row of each matrix field."""
    return {"x": meta.n_x, "z": meta.n_z, "y": meta.n_y, "lam": meta.n_g, "u": meta.n_u,
            "du": meta.n_u}


def log_arrays(meta: KernelMeta, rows: int) -> dict[str, np.ndarray]:
    """Zeroed log buffers for ``rows`` rows of a model (see LOG_FIELDS)."""
    widths = row_widths(meta)
    return {k: np.zeros((rows, widths[k])) if k in MATRIX_FIELDS else np.zeros(rows)
            for k in LOG_FIELDS}


def logged_rows(n_steps: int, log_every: int) -> int:
    """Rows a run of n_steps logs: the initial state, every log_every-th step and the last."""
    return 1 + n_steps // log_every + (1 if n_steps % log_every else 0)


def row_bytes(meta: KernelMeta) -> int:
    """Bytes of one logged row in memory."""
    return 8 * (3 + meta.n_x + meta.n_z + meta.n_y + meta.n_g + 2 * meta.n_u)


def csv_columns(meta: KernelMeta) -> list[tuple[str, str, int | None]]:
    """(column name, log field, index in it) of the results file: t, per body BODY.rx ry rz
    vx vy vz (CoG position and velocity in the world frame [m, m/s]), then the outputs."""
    cols: list[tuple[str, str, int | None]] = [("t", "t", None)]
    for b in meta.bodies:
        cols += [(f"{b.name}.{c}", "x", b.x[0] + k) for k, c in enumerate(("rx", "ry", "rz"))]
        cols += [(f"{b.name}.{c}", "z", b.z[0] + k) for k, c in enumerate(("vx", "vy", "vz"))]
    cols += [(out.name, "y", k) for k, out in enumerate(meta.outputs)]
    return cols


class MemoryLog:
    """Every row in memory, in buffers that grow by doubling."""

    def __init__(self, meta: KernelMeta, expected_rows: int = 1024):
        self.meta, self.kept = meta, 0
        self.arrays = log_arrays(meta, max(1, expected_rows))

    def add(self, arrays: dict, n: int) -> None:
        """Copy the first ``n`` rows of the chunk buffers ``arrays``."""
        self._store(arrays, 0, n, 1)

    def _store(self, arrays: dict, first: int, n: int, every: int) -> None:
        count = len(range(first, n, every))
        if not count:
            return
        need = self.kept + count
        if need > len(self.arrays["t"]):
            grown = log_arrays(self.meta, max(need, 2 * len(self.arrays["t"])))
            for k in LOG_FIELDS:
                grown[k][:self.kept] = self.arrays[k][:self.kept]
            self.arrays = grown
        for k in LOG_FIELDS:
            self.arrays[k][self.kept:need] = arrays[k][first:n:every]
        self.kept = need

    def close(self) -> None:
        """Nothing to finish in memory."""


class StreamLog(MemoryLog):
    """Every row to a results file as it comes; every ``keep_every``-th row (and the last)
    in memory for the Result (plots, summaries). ``path`` is created or truncated on open;
    its suffix chooses the format (:mod:`.formats`: .csv or .parquet).

    ``channels``: the :class:`~.channels.ChannelSet` of the file's columns (default the
    default channels); a writer thread computes them and writes them while the runtime
    computes the next chunk. ``metadata``: the file's metadata (model, parameters, ...);
    with ``finish_on_close`` false the file stays open after :meth:`close` until
    :meth:`finish` gives the final metadata (the run's summary is known only then)."""

    def __init__(self, meta: KernelMeta, path: Path, keep_every: int = 1,
                 expected_rows: int = 1024, channels=None, metadata: dict | None = None,
                 finish_on_close: bool = True):
        from .channels import ChannelSet
        from .formats import open_sink

        super().__init__(meta, expected_rows)
        self.path, self.keep_every = Path(path), max(1, int(keep_every))
        self.channels = channels if channels is not None else ChannelSet(meta)
        self.channels.reset()
        self.metadata, self.finish_on_close = dict(metadata or {}), finish_on_close
        self.written = 0              # rows streamed to the file
        self._last: dict | None = None   # the last row seen, kept at close if skipped
        self._sink = open_sink(self.path, self.channels.names, self.channels.units,
                               self.channels.frames, self.metadata)
        # bounded: a slow disk makes the run wait instead of filling the memory
        self._queue: queue.Queue = queue.Queue(maxsize=4)
        self._error: BaseException | None = None
        self._drained = self._finished = False
        self._thread = threading.Thread(target=self._write_loop, daemon=True)
        self._thread.start()

    def add(self, arrays: dict, n: int) -> None:
        if self._error is not None:
            raise OSError(f"writing {self.path}: {self._error}") from self._error
        if n == 0:
            return
        self._queue.put({k: np.array(arrays[k][:n]) for k in LOG_FIELDS})
        self.written += n
        # rows kept by their global index, so the stride does not restart each chunk
        first = (-(self.written - n)) % self.keep_every
        self._store(arrays, first, n, self.keep_every)
        last_kept = first + ((n - 1 - first) // self.keep_every) * self.keep_every
        self._last = None if last_kept == n - 1 else {k: arrays[k][n - 1:n].copy()
                                                       for k in LOG_FIELDS}

    def _write_loop(self) -> None:
        while True:
            rows = self._queue.get()
            if rows is None:
                return
            if self._error is not None:
                continue
            try:
                self._sink.write(self.channels.evaluate(rows, len(rows["t"])))
            except BaseException as exc:    # reported by add() or close()
                self._error = exc

    def _drain(self) -> None:
        """Keep the last row in memory (once) and wait for the writer to write the rest."""
        if self._drained:
            return
        self._drained = True
        if self._last is not None:
            self._store(self._last, 0, 1, 1)
            self._last = None
        self._queue.put(None)
        self._thread.join()

    def _raise(self) -> None:
        if self._error is not None:
            raise OSError(f"writing {self.path}: {self._error}") from self._error

    def close(self) -> None:
        """Write what is queued and keep the last row in memory (once); close the file too
        unless ``finish_on_close`` is false (then :meth:`finish` does)."""
        self._drain()
        if self.finish_on_close:
            self.finish()
        self._raise()

    def finish(self, metadata: dict | None = None) -> None:
        """Close the file with ``metadata`` (default the one given at open), once."""
        self._drain()
        if metadata is not None:
            self.metadata = dict(metadata)
        if not self._finished:
            self._finished = True
            try:
                self._sink.close(self.metadata)
            except BaseException as exc:
                self._error = self._error or exc
        self._raise()
