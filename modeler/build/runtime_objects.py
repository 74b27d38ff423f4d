"""The shared C runtime's object files, compiled once per toolchain and cached.

Every model library links the same runtime (``templates/c/runtime``), so its objects are
built once per compiler, runtime flags and CPU (with ``-march=native``) into
``<cache>/runtime/<key>/`` and reused by every later model. :func:`start` begins that
compile in a background thread, one compiler process at a time, so that it runs on a
spare core while the model is derived; :meth:`RuntimeBuild.objects` waits for it. Each
object is checked against its checksum before reuse, as the libraries are (a damaged one
is compiled again, with a warning), and ``runtime/`` and its folders must be the user's own
and writable by no one else (:mod:`modeler.build.safety`, else CacheError).
"""
from __future__ import annotations

import hashlib
import logging
import os
import shutil
import tempfile
import threading
from pathlib import Path

from modeler import resources
from modeler.build.checksums import matches_sidecar, write_sidecar
from modeler.build.config import BuildConfig
from modeler.build.errors import CompileError
from modeler.build.safety import check_private, prepare_root, private_folder

log = logging.getLogger(__name__)

#: Folder of the runtime objects under the cache root.
FOLDER = "runtime"


def runtime_key(config: BuildConfig) -> str:
    """Hash of the runtime sources, the compiler identity, the runtime flags and the CPU."""
    from modeler.build.library import compiler_identity, cpu_if_native

    flags = config.all_runtime_flags()
    h = hashlib.sha256()
    for name, text in sorted(resources.runtime_sources().items()):
        h.update(name.encode() + b"\0" + text.encode() + b"\0")
    h.update(compiler_identity(config.compiler()).encode() + b"\0")
    h.update("\0".join(flags).encode() + b"\0" + cpu_if_native(flags).encode())
    return h.hexdigest()


def _names() -> list[str]:
    return sorted(n[:-2] + ".o" for n in resources.runtime_sources() if n.endswith(".c"))


def _damaged(folder: Path) -> str | None:
    """The first object of ``folder`` that is missing or differs from its checksum (None if
    all are intact)."""
    return next((name for name in _names() if not matches_sidecar(folder / name)), None)


def _intact(folder: Path) -> bool:
    """Are all objects there and equal to their checksums?"""
    return _damaged(folder) is None


class RuntimeBuild:
    """The runtime objects of one configuration: cached, or being compiled."""

    def __init__(self, root: Path, config: BuildConfig):
        root = prepare_root(root)
        check_private(root / FOLDER)
        self.folder = root / FOLDER / runtime_key(config)[:16]
        check_private(self.folder)
        self.compiled = False
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None
        damaged = _damaged(self.folder)
        if damaged is not None:
            if self.folder.exists():
                log.warning("cached runtime object %s does not match its checksum: "
                            "rebuilding", self.folder / damaged)
            self.compiled = True
            self._thread = threading.Thread(target=self._compile, args=(config,), daemon=True)
            self._thread.start()

    def _compile(self, config: BuildConfig) -> None:
        from modeler.build.library import run_all

        try:
            private_folder(self.folder.parent)
            tmp = Path(tempfile.mkdtemp(dir=self.folder.parent, prefix=".build-"))
            try:
                for name, text in resources.runtime_sources().items():
                    (tmp / name).write_text(text)
                cmds = [[config.compiler(), *config.all_runtime_flags(), "-I", str(tmp), "-c",
                         str(tmp / (name[:-2] + ".c")), "-o", str(tmp / name)]
                        for name in _names()]
                run_all(cmds, 1)
                for name in _names():
                    write_sidecar(tmp / name)
                    (tmp / (name[:-2] + ".c")).unlink()
                for name in resources.runtime_sources():
                    (tmp / name).unlink(missing_ok=True)
                if self.folder.exists():          # damaged, or built meanwhile by another run
                    shutil.rmtree(self.folder, ignore_errors=True)
                try:
                    os.replace(tmp, self.folder)
                except OSError:                   # another process put an intact one there
                    if not _intact(self.folder):
                        raise
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
        except BaseException as exc:     # reported by objects(), in the caller's thread
            self._error = exc

    def objects(self) -> list[Path]:
        """The object files, once compiled; raises CompileError if the compile failed."""
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if self._error is not None:
            if isinstance(self._error, CompileError):
                raise self._error
            raise CompileError(f"shared runtime: {self._error}") from self._error
        return [self.folder / name for name in _names()]


def start(root: Path, config: BuildConfig) -> RuntimeBuild:
    """The runtime objects of ``config`` under ``root``: from the cache, else compiling."""
    return RuntimeBuild(root, config)
