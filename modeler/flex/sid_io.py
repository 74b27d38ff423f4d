"""SID files: NumPy ``.npz`` without pickles (format described in ``docs/sid-format.md``)."""
from __future__ import annotations

import json
import math
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .sid import ARRAY_FIELDS, SID, InterfaceNode, Problem, SIDError

FORMAT_VERSION = 1
FORMAT_NAME = "modeler-sid"
_NODE_KEYS = ("node_ids", "node_origin0", "node_phi", "node_AP0")


def save_sid(sid: SID, path: str | Path) -> None:
    """Write ``sid`` to ``path`` (``.npz``; the name is used as given)."""
    header = {"format": FORMAT_NAME, "name": sid.name, "nq": sid.nq,
              "node_rotations": bool(sid.nodes) and sid.nodes[0].psi is not None,
              "metadata": sid.metadata}
    arrays: dict[str, np.ndarray] = {name: np.asarray(getattr(sid, name)) for name in ARRAY_FIELDS}
    arrays["m"] = np.array(sid.m)
    arrays["node_ids"] = np.array([n.id for n in sid.nodes], dtype=np.int64)
    arrays["node_origin0"] = np.array([n.origin0 for n in sid.nodes]).reshape(-1, 3)
    arrays["node_phi"] = np.array([n.phi for n in sid.nodes]).reshape(-1, 3, sid.nq)
    arrays["node_AP0"] = np.array([n.AP0 for n in sid.nodes]).reshape(-1, 3, 3)
    if header["node_rotations"]:
        arrays["node_psi"] = np.array([n.psi for n in sid.nodes])
    with open(path, "wb") as fh:
        np.savez(fh, format_version=np.array(FORMAT_VERSION, dtype=np.int64),
                 metadata=np.array(json.dumps(header, sort_keys=True)), **arrays)


def load_sid(path: str | Path) -> SID:
    """Read and validate an SID file; raises :class:`SIDError` listing every problem."""
    raw = _read_npz(path)
    version = raw.pop("format_version", None)
    if version is None or version.shape != () or not np.issubdtype(version.dtype, np.integer):
        raise SIDError([("format_version", f"integer {FORMAT_VERSION}", _describe(version))],
                       f"{path}: not an SID file")
    if int(version) != FORMAT_VERSION:
        raise SIDError([("format_version", f"{FORMAT_VERSION} (the only version this modeler "
                         "reads)", str(int(version)))], f"{path}: unsupported SID format version")
    problems: list[Problem] = []
    header = _header(raw.pop("metadata", None), problems)
    expected = set(ARRAY_FIELDS) | {"m", *_NODE_KEYS}
    if header.get("node_rotations"):
        expected.add("node_psi")
    for key in sorted(expected - raw.keys()):
        problems.append((key, "present", "missing"))
    for key in sorted(raw.keys() - expected):
        problems.append((key, "no such field in version 1", "an unknown field"))
    if problems:
        raise SIDError(problems, f"{path}: invalid SID file")
    try:
        return SID(name=header["name"], m=_scalar(raw["m"]), nodes=_nodes(raw),
                   metadata=header["metadata"], **{k: raw[k] for k in ARRAY_FIELDS})
    except SIDError as exc:
        raise SIDError(exc.problems, f"{path}: invalid SID file") from None


#: Largest expansion of a deflated zip member (deflate's limit is about 1032:1): bounds what
#: a member may claim to hold by the bytes the file really has.
_MAX_DEFLATE_RATIO = 1100


def _fail(path, expected: str, got: str, what: str = "cannot read SID file") -> SIDError:
    return SIDError([("file", expected, got)], f"{path}: {what}")


def _read_npz(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of the archive, each read only after its header passed
    :func:`_check_headers` (so a header claiming a huge shape allocates nothing)."""
    try:
        with open(path, "rb") as fh:
            magic = fh.read(6)
        size = os.path.getsize(path)
    except OSError as exc:
        raise _fail(path, "a readable file", exc.strerror or str(exc)) from None
    if magic.startswith(b"\x93NUMPY"):
        raise _fail(path, "an .npz archive", "a single .npy array", "not an SID file")
    if magic.startswith(b"\x80"):
        raise _fail(path, "an .npz archive of plain numeric arrays", "pickled data (refused)")
    if not magic.startswith(b"PK"):
        raise _fail(path, "an .npz archive", "neither a zip archive nor NumPy data",
                    "not an SID file")
    try:
        with zipfile.ZipFile(path) as zf:
            headers = _check_headers(path, zf, size)
            return {key: _read_member(zf, info) for key, (info, _) in headers.items()}
    except (ValueError, zipfile.BadZipFile, EOFError, OSError, NotImplementedError) as exc:
        if isinstance(exc, SIDError):
            raise
        raise _fail(path, "an .npz archive of plain numeric arrays", str(exc)) from None


def _read_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo) -> np.ndarray:
    with zf.open(info) as fh:
        return np.lib.format.read_array(fh, allow_pickle=False)


def _npy_header(zf: zipfile.ZipFile, info: zipfile.ZipInfo):
    """(shape, dtype, header bytes) of a member, from its first bytes only."""
    with zf.open(info) as fh:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
        else:
            shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
        return shape, dtype, fh.tell()


def _check_headers(path, zf: zipfile.ZipFile, size: int) -> dict[str, tuple]:
    """Every member's ``(ZipInfo, (shape, dtype))`` by key, or an :class:`SIDError` naming
    each field whose header is unreadable, not plain numbers, or claims more data than the
    file holds."""
    problems: list[Problem] = []
    out: dict[str, tuple] = {}
    for info in zf.infolist():
        key = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
        if not info.filename.endswith(".npy"):
            problems.append((key, "an .npy array member", "another file in the archive"))
            continue
        limit = info.compress_size * (1 if info.compress_type == zipfile.ZIP_STORED
                                      else _MAX_DEFLATE_RATIO)
        if info.compress_size > size or info.file_size > limit:
            problems.append((key, f"at most the {size} bytes the file holds",
                             f"a member claiming {info.file_size} bytes"))
            continue
        try:
            shape, dtype, header = _npy_header(zf, info)
        except (ValueError, EOFError, zipfile.BadZipFile) as exc:
            problems.append((key, "a readable .npy header", str(exc)))
            continue
        if dtype.hasobject:
            problems.append((key, "plain numbers or text", "pickled object arrays (refused)"))
            continue
        if dtype.kind not in "biufU":
            problems.append((key, "plain numbers or text", f"dtype {dtype} (refused)"))
            continue
        need = math.prod(shape) * dtype.itemsize
        if need > info.file_size - header:
            problems.append((key, f"data for its shape within the file ({size} bytes)",
                             f"shape {shape} of {dtype}, {need} bytes"))
            continue
        out[key] = (info, (tuple(shape), dtype))
    if problems:
        raise SIDError(problems, f"{path}: invalid SID file")
    return out


def _header(value: np.ndarray | None, problems: list[Problem]) -> dict[str, Any]:
    if value is None or value.shape != () or value.dtype.kind != "U":
        problems.append(("metadata", "a JSON string", _describe(value)))
        return {}
    try:
        header = json.loads(str(value))
    except json.JSONDecodeError as exc:
        problems.append(("metadata", "valid JSON", str(exc)))
        return {}
    if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
        problems.append(("metadata.format", repr(FORMAT_NAME), repr(header.get("format")
                                                                    if isinstance(header, dict) else header)))
        return {}
    for key, kind in (("name", str), ("metadata", dict), ("node_rotations", bool)):
        if not isinstance(header.get(key), kind):
            problems.append((f"metadata.{key}", kind.__name__, repr(header.get(key))))
    return header


def _nodes(raw: dict[str, np.ndarray]) -> tuple[InterfaceNode, ...]:
    ids = raw["node_ids"]
    n = ids.shape[0] if ids.ndim == 1 else -1
    problems: list[Problem] = []
    if n < 0 or not np.issubdtype(ids.dtype, np.integer):
        problems.append(("node_ids", "a 1-D integer array", _describe(ids)))
    for key in ("node_origin0", "node_phi", "node_AP0", "node_psi"):
        if key in raw and (raw[key].ndim < 1 or raw[key].shape[0] != n):
            problems.append((key, f"one entry per node ({n})", _describe(raw[key])))
    if problems:
        raise SIDError(problems)
    psi = raw.get("node_psi")
    return tuple(InterfaceNode(int(ids[i]), raw["node_origin0"][i], raw["node_phi"][i],
                               None if psi is None else psi[i], raw["node_AP0"][i])
                 for i in range(n))


def _scalar(value: np.ndarray) -> float:
    if value.shape != () or value.dtype.kind not in "fi":
        raise SIDError([("m", "a scalar number", _describe(value))])
    return float(value)


def _describe(value: np.ndarray | None) -> str:
    return "missing" if value is None else f"{value.dtype} array of shape {value.shape}"
