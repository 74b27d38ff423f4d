"""Results files: CSV with a sidecar units JSON, or Parquet, chosen by the file's suffix.

A results file is a table of channels (:mod:`.channels`), one row per logged step, with a
unit and a frame per column and the run's metadata (model, parameters, options, toolchain
versions, summary):

- ``.csv``: a header row of names, then one row of ``%.17g`` numbers per step (they read
  back as the same doubles); units, frames and metadata go into the sidecar
  ``<stem>.units.json`` beside it (written when the file is opened, again with the summary
  when it is finished), so the CSV itself stays plain numbers for any reader;
- ``.parquet``: float64 columns, each field's metadata holding ``unit`` and ``frame``,
  the file's key ``modeler`` the metadata as JSON; rows are written in row groups of at
  most :data:`ROW_GROUP_ROWS` rows as they come, so a long run keeps bounded memory. The
  file is readable once finished (Parquet's footer is written last): a killed run leaves a
  CSV readable up to its last flush, a Parquet file not.

:class:`ResultTable` is what :func:`read_table` gives back from either format, equal
values, units, frames and metadata.
"""
from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: results file suffix -> format
FORMATS = {".csv": "csv", ".parquet": "parquet"}

#: rows per Parquet row group (fewer at the end of a run)
ROW_GROUP_ROWS = 1 << 14

#: the Parquet file-metadata key of the run's metadata (JSON)
METADATA_KEY = "modeler"


def format_of(path, what: str = "--out") -> str:
    """The results format of ``path`` by its suffix; ValueError for any other suffix."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"{what} {path}: unknown results format {suffix or '(no suffix)'!r}; "
                         f"expected a file ending in {' or '.join(FORMATS)}")
    return FORMATS[suffix]


def sidecar(path) -> Path:
    """The units JSON beside a CSV results file: ``<stem>.units.json``."""
    path = Path(path)
    return path.with_name(path.stem + ".units.json")


@dataclass
class ResultTable:
    """A results file's content: ``data`` (column name -> (n,) float array, in file
    order), ``units`` and ``frames`` (column name -> str) and ``metadata`` (dict: model,
    parameters, options, versions, summary)."""

    data: dict[str, np.ndarray]
    units: dict[str, str]
    frames: dict[str, str] = field(default_factory=dict)
    metadata: dict = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        return self.data["t"]

    @property
    def summary(self) -> dict:
        return self.metadata.get("summary", {})

    def columns(self) -> dict[str, np.ndarray]:
        return dict(self.data)

    def column(self, name: str) -> np.ndarray:
        if name not in self.data:
            raise KeyError(f"no result column {name!r}; known: {', '.join(self.data)}")
        return self.data[name]

    def to_pandas(self):
        """A pandas DataFrame of the columns, the units in ``df.attrs["units"]`` (and the
        frames and metadata in ``attrs`` too)."""
        import pandas as pd

        df = pd.DataFrame(self.data)
        df.attrs.update(units=dict(self.units), frames=dict(self.frames),
                        metadata=self.metadata)
        return df


def _json(metadata: dict) -> str:
    return json.dumps(metadata, default=_plain, allow_nan=True)


def _plain(value):
    """JSON for NumPy scalars and arrays, paths and tuples in the metadata."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


class CsvSink:
    """Rows to a CSV file, units and metadata to its sidecar JSON."""

    def __init__(self, path, names, units, frames, metadata):
        self.path, self.names = Path(path), list(names)
        self.units, self.frames = dict(units), dict(frames)
        self._fh = self.path.open("w", newline="")
        csv.writer(self._fh).writerow(self.names)
        self._fh.flush()
        self._fmt = ",".join(["%.17g"] * len(self.names)) + "\n"
        self._write_sidecar(metadata)

    def _write_sidecar(self, metadata: dict) -> None:
        text = _json({"file": self.path.name, "units": self.units, "frames": self.frames,
                      "metadata": metadata})
        sidecar(self.path).write_text(text + "\n")

    def write(self, block: np.ndarray) -> None:
        # one format string per row runs in C
        self._fh.writelines(self._fmt % tuple(row) for row in block.tolist())
        self._fh.flush()

    def close(self, metadata: dict | None = None) -> None:
        if self._fh.closed:
            return
        self._fh.close()
        if metadata is not None:
            self._write_sidecar(metadata)


class ParquetSink:
    """Rows to a Parquet file in row groups; units per field, metadata in the footer."""

    def __init__(self, path, names, units, frames, metadata):
        import pyarrow as pa
        import pyarrow.parquet as pq

        self._pa, self.path = pa, Path(path)
        self.names = list(names)
        self.schema = pa.schema([pa.field(n, pa.float64(), metadata={
            "unit": units.get(n, ""), "frame": frames.get(n, "")}) for n in self.names])
        self._writer = pq.ParquetWriter(str(self.path), self.schema, compression="zstd")
        self._metadata = metadata
        self._pending: list[np.ndarray] = []
        self._rows = 0

    def write(self, block: np.ndarray) -> None:
        self._pending.append(np.asarray(block, dtype=float))
        self._rows += len(block)
        if self._rows >= ROW_GROUP_ROWS:
            self._flush()

    def _flush(self) -> None:
        if not self._rows:
            return
        block = np.concatenate(self._pending) if len(self._pending) > 1 else self._pending[0]
        arrays = [self._pa.array(np.ascontiguousarray(block[:, k])) for k in
                  range(len(self.names))]
        self._writer.write_table(self._pa.Table.from_arrays(arrays, schema=self.schema))
        self._pending, self._rows = [], 0

    def close(self, metadata: dict | None = None) -> None:
        if self._writer is None:
            return
        self._flush()
        self._writer.add_key_value_metadata(
            {METADATA_KEY: _json(metadata if metadata is not None else self._metadata)})
        self._writer.close()
        self._writer = None


def open_sink(path, names, units, frames, metadata: dict | None = None):
    """A writer of results rows to ``path`` in the format of its suffix: ``write(block)``
    ((rows, columns) floats) and ``close(metadata)``."""
    kind = format_of(path)
    sink = CsvSink if kind == "csv" else ParquetSink
    return sink(path, names, units, frames, dict(metadata or {}))


def write_table(table: ResultTable, path) -> Path:
    """A :class:`ResultTable` to a results file in the format of ``path``'s suffix."""
    path = Path(path)
    sink = open_sink(path, list(table.data), table.units, table.frames, table.metadata)
    n = len(next(iter(table.data.values()))) if table.data else 0
    sink.write(np.column_stack(list(table.data.values())) if table.data else np.zeros((n, 0)))
    sink.close(table.metadata)
    return path


def read_table(path) -> ResultTable:
    """A results file (CSV with its sidecar, or Parquet) as a :class:`ResultTable`."""
    path = Path(path)
    kind = format_of(path, "results file")
    if kind == "parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(str(path))
        schema = table.schema
        # the footer's key-value metadata (written at close), not the schema's
        raw = (pq.read_metadata(str(path)).metadata or {}).get(METADATA_KEY.encode(), b"{}")
        data = {n: table.column(n).to_numpy().astype(float, copy=False) for n in
                schema.names}
        fmeta = {f.name: {k.decode(): v.decode() for k, v in (f.metadata or {}).items()}
                 for f in schema}
        return ResultTable(data, {n: fmeta[n].get("unit", "") for n in schema.names},
                           {n: fmeta[n].get("frame", "") for n in schema.names},
                           json.loads(raw))
    with path.open(newline="") as fh:
        names = next(csv.reader(fh))
        values = np.loadtxt(fh, delimiter=",", ndmin=2) if names else np.zeros((0, 0))
    values = values.reshape(-1, len(names))
    side = sidecar(path)
    info = json.loads(side.read_text()) if side.is_file() else {}
    units, frames = info.get("units", {}), info.get("frames", {})
    return ResultTable({n: values[:, k] for k, n in enumerate(names)},
                       {n: units.get(n, "") for n in names},
                       {n: frames.get(n, "") for n in names}, info.get("metadata", {}))
