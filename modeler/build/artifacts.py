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
and the library or module, and the SHA-256 of each generated source and of the library or
module. Entries are JSON manifests under ``<cache root>/artifacts/``; the generated sources
and libraries stay in content-addressed folders beside them (``<model>-<backend>-<digest>``),
so two keys with the same kernels (say, two manoeuvres of one model) share one library.

A hit is verified before anything in it is loaded: the folders are the user's own and
writable by no one else (:mod:`modeler.build.safety`, else CacheError), and every recorded
file matches its checksum. A truncated, emptied, replaced or missing file makes the entry a
miss with one warning; its kernel folder is removed, so the rebuild starts from fresh
sources and never links or loads the damaged ones.
"""
from __future__ import annotations

import functools
import hashlib
import json
import logging
import os
import shutil
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

from ..kernel_meta import KernelMeta
from .checksums import file_digest
from .safety import check_private, prepare_root, private_folder, write_atomic

log = logging.getLogger(__name__)

#: 2: entries record the SHA-256 of every generated source
FORMAT = 2
ARTIFACTS = "artifacts"


def cache_root() -> Path:
    """``$MODELER_CACHE`` (unset or empty: ``~/.cache/modeler``); neither created nor
    checked here (:func:`modeler.build.safety.prepare_root` does both)."""
    return Path(os.environ.get("MODELER_CACHE") or Path.home() / ".cache" / "modeler")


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
        """The folder of the sources and the library: beside ``artifacts/``, so a moved
        cache still finds its kernels."""
        return self.path.parent.parent / self.manifest["kernel_dir"]

    @property
    def artifact(self) -> Path:
        """The library (C) or the kernel module (NumPy)."""
        return self.kernel_dir / self.manifest["artifact"]


def entry_path(root: Path, name: str, backend: str, key: str) -> Path:
    return root / ARTIFACTS / f"{name}-{backend}-{key[:24]}.json"


def lookup(root: Path, name: str, backend: str, key: str) -> tuple[Entry | None, str]:
    """The verified entry of ``key``, or None and why not (for the log). The root is created
    (mode 0700) if missing; raises CacheError if it, ``artifacts/`` or the entry's kernel
    folder is another user's or writable by group or others."""
    root = prepare_root(root)
    check_private(root / ARTIFACTS)
    path = entry_path(root, name, backend, key)
    try:
        manifest = json.loads(path.read_text())
        if not isinstance(manifest, dict):
            raise ValueError(f"a JSON {type(manifest).__name__}, not an object")
    except FileNotFoundError:
        return None, "no entry"
    except (OSError, ValueError) as exc:
        log.warning("cached entry %s is unreadable (%s): rebuilding", path, exc)
        return None, f"unreadable entry {path}: {exc}"
    if manifest.get("format") != FORMAT or manifest.get("key") != key:
        return None, f"entry {path} is of another format or key"
    entry = Entry(path, manifest)
    try:
        entry.meta  # noqa: B018  (parsed here so that a hit never fails on it later)
        kernel_dir = entry.kernel_dir
        reads, sources = dict(manifest["reads"]), dict(manifest["sources"])
        recorded = {**sources, manifest["artifact"]: manifest["artifact_sha256"]}
        if any(Path(f).name != f or f in ("", ".", "..")
               for f in [*recorded, manifest["kernel_dir"]]):
            raise ValueError("a recorded file or folder name that is a path")
    except (KeyError, TypeError, ValueError) as exc:
        log.warning("cached entry %s is damaged (%r): rebuilding", path, exc)
        return None, f"entry {path} is damaged: {exc!r}"
    for file, digest in reads.items():       # the model's own files: a change is no damage
        try:
            if file_digest(Path(file)) != digest:
                return None, f"{file} changed since the entry was written"
        except OSError:
            return None, f"{file} is gone"
    if not kernel_dir.is_dir():
        log.warning("cached kernel folder %s is missing: rebuilding", kernel_dir)
        return None, f"{kernel_dir} is gone"
    check_private(kernel_dir, "kernel folder")
    for file, digest in sorted(recorded.items()):
        bad = _damage(kernel_dir / file, digest)
        if bad:
            log.warning("cached %s %s: rebuilding", kernel_dir / file, bad)
            discard(root, kernel_dir)
            return None, f"{kernel_dir / file} {bad}"
    return entry, "hit"


def _damage(path: Path, digest: str) -> str | None:
    """Why ``path`` is not the file of SHA-256 ``digest`` (None if it is)."""
    try:
        if file_digest(path) == digest:
            return None
    except FileNotFoundError:
        return "is missing"
    except OSError as exc:
        return f"cannot be read ({exc.strerror})"
    return "does not match its checksum"


def discard(root: Path, folder: Path) -> None:
    """Remove a damaged kernel folder: renamed away first, so that no run sees half of it,
    then deleted (a process that has its library loaded keeps its mapping)."""
    trash = Path(root) / f".damaged_{uuid.uuid4().hex}"
    try:
        os.rename(folder, trash)
    except OSError:              # already discarded by another run
        return
    shutil.rmtree(trash, ignore_errors=True)


def source_digests(kernel_dir: Path, artifact: str) -> dict[str, str]:
    """SHA-256 of every generated file in ``kernel_dir`` but ``artifact`` and the compiled
    libraries (other builds of the same sources) and their checksums."""
    return {p.name: file_digest(p) for p in sorted(Path(kernel_dir).iterdir())
            if p.is_file() and p.name != artifact and not p.name.startswith(".")
            and not p.name.endswith((".so", ".sha256"))}


def store(root: Path, name: str, backend: str, key: str, parts: dict, reads, meta: KernelMeta,
          signatures: dict, kernel_dir: Path, artifact: str, generate_s: float) -> Entry:
    """Write the entry of ``key`` (atomically: a reader sees the old one or the new one).
    A failed write only costs the next run a rebuild: logged, never raised."""
    kernel_dir = Path(kernel_dir)
    path = entry_path(Path(root), name, backend, key)
    try:
        if kernel_dir.resolve().parent != Path(root).resolve():
            raise OSError(f"the kernel folder {kernel_dir} is not in the cache {root}")
        manifest = {
            "format": FORMAT, "key": key, "parts": parts,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "reads": {str(p): file_digest(Path(p)) for p in sorted(map(str, reads))},
            "meta": meta.to_dict(), "signatures": signatures,
            "kernel_dir": kernel_dir.name, "artifact": artifact,
            "artifact_sha256": file_digest(kernel_dir / artifact),
            "sources": source_digests(kernel_dir, artifact),
            "generate_s": generate_s,
        }
        private_folder(path.parent)
        write_atomic(path, json.dumps(manifest, sort_keys=True).encode())
    except OSError as exc:
        log.warning("cannot write the cache entry %s (%s): the next run rebuilds", path, exc)
        return Entry(path, {})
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
        if path.is_dir() and not path.name.startswith("."):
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
