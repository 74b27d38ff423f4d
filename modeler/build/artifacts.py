"""The artifact cache: a model's built kernels, found again without deriving anything.

An entry is keyed *before* derivation, by a hash of

- the model file's bytes and the model arguments (converted to the function's types),
- the versions of modeler, CasADi, SymPy, jinja2, NumPy and Python, and a hash of modeler's
  own sources and templates (so an edited checkout never reuses stale kernels),
- the backend and the step Jacobian variant,
- the build configuration (:class:`~modeler.build.config.BuildConfig`: code layout, and for
  C the compiler's identity, every flag set and the CPU with ``-march=native``).

Each entry also lists the model's own files read while the model was built (local modules,
data files such as a SID) with their hashes: a changed file misses. The entry holds the
kernel description (``meta``), the kernels' signatures, the folder of the generated sources
and the library or module, and checksums of those; a truncated or replaced library misses
too. Entries are JSON manifests under ``<cache root>/artifacts/``; the generated sources and
libraries stay in content-addressed folders beside them (``<model>-<backend>-<digest>``),
so two keys with the same kernels (say, two manoeuvres of one model) share one library.
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from ..kernel_meta import KernelMeta

FORMAT = 1
ARTIFACTS = "artifacts"


def cache_root() -> Path:
    """``$MODELER_CACHE``, default ``~/.cache/modeler``."""
    return Path(os.environ.get("MODELER_CACHE", Path.home() / ".cache" / "modeler"))


def file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def modeler_fingerprint() -> str:
    """A hash of modeler's Python sources and templates (not the shipped models: those are
    hashed as the files a model reads)."""
    from .. import resources

    package = Path(__file__).resolve().parents[1]
    models = resources.models_dir().resolve()
    h = hashlib.sha256()
    for root in (package, resources.template_dir().resolve()):
        for path in sorted(root.rglob("*")):
            if (path.suffix not in (".py", ".jinja", ".c", ".h") or "__pycache__" in path.parts
                    or path.is_relative_to(models)):
                continue
            h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def toolchain_versions() -> dict[str, str]:
    """Versions that decide the generated code (read from the installed metadata)."""
    from importlib.metadata import PackageNotFoundError, version

    from .. import __version__

    out = {"modeler": __version__, "python": sys.version.split()[0]}
    for name in ("casadi", "sympy", "jinja2", "numpy"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "absent"
    return out


def _canonical(value):
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    return repr(value)


def artifact_key(source, backend: str, jacobian: str, config) -> tuple[str, dict]:
    """The key of ``source`` (a :class:`~modeler.loader.ModelFile`) built for ``backend``
    with ``jacobian`` and the :class:`~modeler.build.config.BuildConfig` ``config``, and the
    parts it hashes."""
    parts = {
        "format": FORMAT,
        "model": source.name,
        "model_file": file_digest(source.path),
        "args": {k: _canonical(v) for k, v in sorted(source.kwargs.items())},
        "versions": toolchain_versions(),
        "modeler_sources": modeler_fingerprint(),
        "backend": backend,
        "jacobian": jacobian,
        "codegen": config.codegen.as_dict(),
    }
    if backend == "c":
        from .library import toolchain_identity

        parts["toolchain"] = hashlib.sha256(toolchain_identity(config).encode()).hexdigest()
    key = hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()
    return key, parts


@dataclass(frozen=True)
class Entry:
    """A cache entry, as read back: its manifest file and contents."""

    path: Path
    manifest: dict

    @property
    def meta(self) -> KernelMeta:
        return KernelMeta.from_dict(self.manifest["meta"])

    @property
    def kernel_dir(self) -> Path:
        return Path(self.manifest["kernel_dir"])

    @property
    def artifact(self) -> Path:
        """The library (C) or the kernel module (NumPy)."""
        return self.kernel_dir / self.manifest["artifact"]


def entry_path(root: Path, name: str, backend: str, key: str) -> Path:
    return root / ARTIFACTS / f"{name}-{backend}-{key[:24]}.json"


def lookup(root: Path, name: str, backend: str, key: str) -> tuple[Entry | None, str]:
    """The valid entry of ``key``, or None and why not (for the log)."""
    path = entry_path(root, name, backend, key)
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        return None, "no entry"
    except (OSError, ValueError) as exc:
        return None, f"unreadable entry {path}: {exc}"
    if manifest.get("format") != FORMAT or manifest.get("key") != key:
        return None, f"entry {path} is of another format or key"
    entry = Entry(path, manifest)
    try:
        entry.meta
    except (KeyError, TypeError, ValueError) as exc:   # written by an older modeler
        return None, f"entry {path} has an unreadable meta: {exc!r}"
    for file, digest in {**manifest["reads"],
                         str(entry.artifact): manifest["artifact_sha256"]}.items():
        try:
            if file_digest(Path(file)) != digest:
                return None, f"{file} changed since the entry was written"
        except OSError:
            return None, f"{file} is gone"
    return entry, "hit"


def store(root: Path, name: str, backend: str, key: str, parts: dict, reads, meta: KernelMeta,
          signatures: dict, kernel_dir: Path, artifact: str, generate_s: float) -> Entry:
    """Write the entry of ``key`` (atomically: a reader sees the old one or the new one)."""
    kernel_dir = Path(kernel_dir).resolve()
    manifest = {
        "format": FORMAT, "key": key, "parts": parts,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "reads": {str(p): file_digest(Path(p)) for p in sorted(map(str, reads))},
        "meta": meta.to_dict(), "signatures": signatures,
        "kernel_dir": str(kernel_dir), "artifact": artifact,
        "artifact_sha256": file_digest(kernel_dir / artifact),
        "generate_s": generate_s,
    }
    path = entry_path(root, name, backend, key)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".json")
    with os.fdopen(fd, "w") as f:
        json.dump(manifest, f, sort_keys=True)
    os.replace(tmp, path)
    return Entry(path, manifest)


def _size(path: Path) -> int:
    if path.is_file():
        return path.stat().st_size
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def entries(root: Path) -> list[dict]:
    """Every entry and kernel folder under ``root``: one dict each (kind, model, backend,
    path, size in bytes, created or modified time), entries first."""
    out = []
    folder = root / ARTIFACTS
    for path in sorted(folder.glob("*.json")) if folder.is_dir() else ():
        try:
            m = json.loads(path.read_text())
            model, backend = m["parts"]["model"], m["parts"]["backend"]
            detail = f"jacobian {m['parts']['jacobian']}, args {m['parts']['args']}"
            when = m["created"]
        except (OSError, ValueError, KeyError):
            model, backend, detail, when = "?", "?", "unreadable", ""
        out.append({"kind": "entry", "model": model, "backend": backend, "path": str(path),
                    "size": _size(path), "when": when, "detail": detail})
    for path in sorted(root.glob("*-*-*")) if root.is_dir() else ():
        if path.is_dir():
            model, backend, _ = path.name.rsplit("-", 2)
            out.append({"kind": "kernels", "model": model, "backend": backend,
                        "path": str(path), "size": _size(path),
                        "when": time.strftime("%Y-%m-%dT%H:%M:%S%z",
                                              time.localtime(path.stat().st_mtime)),
                        "detail": ", ".join(sorted(p.name for p in path.glob("*.so")))})
    runtime = root / "runtime"            # build.runtime_objects.FOLDER: shared by all models
    for path in sorted(runtime.iterdir()) if runtime.is_dir() else ():
        if path.is_dir() and not path.name.startswith("."):
            out.append({"kind": "runtime", "model": "", "backend": "c", "path": str(path),
                        "size": _size(path),
                        "when": time.strftime("%Y-%m-%dT%H:%M:%S%z",
                                              time.localtime(path.stat().st_mtime)),
                        "detail": ", ".join(sorted(p.name for p in path.glob("*.o")))})
    return out


def clean(root: Path, model: str | None = None) -> list[str]:
    """Remove the entries and kernel folders (of ``model`` only, if given); returns the
    removed paths. Nothing outside the cache's own names is touched."""
    removed = []
    for item in entries(root):
        if model is not None and item["model"] != model:
            continue
        path = Path(item["path"])
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)
        removed.append(str(path))
    return removed
