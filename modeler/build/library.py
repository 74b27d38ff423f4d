"""Compile a model's generated C with the shared runtime into a cached shared library.

The compiler, flags and parallelism come from a :class:`~modeler.build.config.BuildConfig`
(default: :meth:`~modeler.build.config.BuildConfig.from_environment`); ``-std=c99 -fPIC``
and, for the link, ``-shared ... -lm`` are always added. The default flags fuse multiply-adds
(``-ffp-contract=fast``), so results depend on the CPU's FMA unit in the last bits; set
``MODELER_CFLAGS`` and ``MODELER_RUNTIME_CFLAGS`` without it for results that do not. The
sources (the kernels may be split into several files) compile in parallel.

The library is cached next to the generated sources under a key hashing the generated
files, the runtime sources, the compiler identity (``$CC --version``), the flags and, for
``-march=native``, the CPU model, and is checked against its checksum before reuse: an
unchanged model never recompiles, a damaged library is rebuilt. Before a compile the
sources in the folder are compared with the generated ones, and a damaged one (emptied,
edited) is written again, so no library is ever linked from them. The folder must be the
user's own and writable by no one else (:mod:`modeler.build.safety`, else CacheError);
the library and its checksum are written to temporary files and renamed into place.
Compiler failures raise :class:`~modeler.build.errors.CompileError` with the command and
output.
"""
from __future__ import annotations

import functools
import hashlib
import logging
import os
import platform
import shlex
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from modeler import resources
from modeler.build.checksums import matches_sidecar, sidecar, write_sidecar
from modeler.build.config import BuildConfig
from modeler.build.errors import CompileError
from modeler.build.safety import check_private, write_atomic

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Library:
    """A compiled model library: path, whether this call compiled it, and how long it took."""

    path: Path
    compiled: bool
    seconds: float
    key: str


def _config(config: BuildConfig | None) -> BuildConfig:
    return config if config is not None else BuildConfig.from_environment()


def compiler(config: BuildConfig | None = None) -> str:
    return _config(config).compiler()


def cflags(size: int = 0, cold: bool = False, config: BuildConfig | None = None,
           own: bool = False) -> tuple[str, ...]:
    """Flags of a generated source of ``size`` bytes (``cold``: a cold kernel's own file;
    ``own``: the file of one long kernel)."""
    return _config(config).flags(size, cold, own)


def is_cold(file_name: str, model_name: str, config: BuildConfig | None = None) -> bool:
    """Is ``file_name`` the own file of one of the configuration's cold kernels?"""
    from modeler.codegen.backends.c.printer import own_file

    return file_name in {own_file(model_name, k) for k in _config(config).cold_kernels}


def runtime_cflags(config: BuildConfig | None = None) -> tuple[str, ...]:
    return _config(config).all_runtime_flags()


@functools.lru_cache(maxsize=8)
def compiler_identity(cc: str) -> str:
    """``cc --version`` output (the first line names compiler and version)."""
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, check=False)
    except OSError as exc:
        raise CompileError(f"cannot run compiler: {cc} --version\n{exc}") from exc
    return out.stdout + out.stderr


@functools.lru_cache(maxsize=1)
def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def runtime_sources() -> dict[str, str]:
    """The shared runtime's C sources and headers (file name -> text)."""
    return resources.runtime_sources()


def all_flags(config: BuildConfig | None = None) -> tuple[str, ...]:
    """Every flag set a build uses (default, large, cold and runtime sources), in one tuple."""
    c = _config(config)
    return (c.flags() + ("--large",) + c.flags(c.large_source_bytes + 1) + ("--cold",)
            + c.flags(cold=True) + ("--runtime",) + c.all_runtime_flags())


def toolchain_identity(config: BuildConfig | None = None) -> str:
    """What besides the sources decides the library's bytes: the compiler's ``--version``,
    the flags and, with -march=native, the CPU model."""
    cc, flags = compiler(config), all_flags(config)
    return compiler_identity(cc) + "\0" + "\0".join(flags) + "\0" + cpu_if_native(flags)


def cpu_if_native(flags) -> str:
    """The CPU model if ``flags`` tune for the build machine (-march=native), else ""."""
    return _cpu() if any("native" in f for f in flags) else ""


def build_key(files: dict[str, str], config: BuildConfig) -> str:
    h = hashlib.sha256()
    for group in (files, runtime_sources()):
        for name in sorted(group):
            h.update(name.encode() + b"\0" + group[name].encode() + b"\0")
    h.update(toolchain_identity(config).encode())
    return h.hexdigest()


def run_all(commands: list[list[str]], limit: int) -> None:
    """Run compiler commands, at most ``limit`` at a time (the next starts when any finishes);
    raise CompileError listing every failure with its command and output."""
    pending, running, failures = list(commands), [], []
    while pending or running:
        while pending and len(running) < limit:
            cmd = pending.pop(0)
            log_file = tempfile.TemporaryFile(mode="w+")
            try:
                proc = subprocess.Popen(cmd, stdout=log_file, stderr=subprocess.STDOUT, text=True)
            except OSError as exc:
                for _, p, _ in running:
                    p.kill()
                raise CompileError(f"cannot run compiler: {shlex.join(cmd)}\n{exc}") from exc
            running.append((cmd, proc, log_file))
        done = [r for r in running if r[1].poll() is not None]
        if not done:
            time.sleep(0.01)
            continue
        for cmd, proc, log_file in done:
            running.remove((cmd, proc, log_file))
            log_file.seek(0)
            out = log_file.read()
            log_file.close()
            if proc.returncode != 0:
                failures.append(f"compilation failed (exit {proc.returncode}): "
                                f"{shlex.join(cmd)}\n{out}")
    if failures:
        raise CompileError("\n".join(failures))


def restore_sources(directory: Path, files: dict[str, str]) -> list[str]:
    """Write again every file of ``files`` that ``directory`` lacks or holds otherwise (an
    emptied or edited cached source), atomically; returns their names."""
    stale = []
    for name, text in sorted(files.items()):
        data = text.encode("utf-8")
        try:
            if (Path(directory) / name).read_bytes() == data:
                continue
        except OSError:
            pass
        log.warning("cached source %s does not match the generated one: rewriting",
                    Path(directory) / name)
        write_atomic(Path(directory) / name, data)
        stale.append(name)
    return stale


def build_library(directory: Path, model_name: str, files: dict[str, str],
                  config: BuildConfig | None = None, runtime=None) -> Library:
    """The shared library of ``model_name`` whose generated ``files`` are in ``directory``.
    ``runtime``: the shared runtime's objects (:func:`runtime_objects.start`, begun early
    by the caller), else they are taken from the cache or compiled here. Raises CacheError
    if ``directory`` or its parent (the cache root) is another user's or writable by group
    or others."""
    config = _config(config)
    directory = Path(directory)
    check_private(directory.parent)
    check_private(directory, "kernel folder")
    cc, flags = config.compiler(), config.flags()
    key = build_key(files, config)
    lib = directory / f"lib{model_name}_{key[:16]}.so"
    intact = matches_sidecar(lib)
    if intact:
        log.info("C library of %s cached: %s", model_name, lib)
        return Library(lib, False, 0.0, key)
    if intact is False:   # a truncated or replaced library would crash the process loading it
        log.warning("cached C library %s does not match its checksum: rebuilding", lib)
    restore_sources(directory, files)
    if runtime is None:
        from modeler.build import runtime_objects
        from modeler.build.artifacts import cache_root

        runtime = runtime_objects.start(cache_root(), config)
    start = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(dir=directory, prefix=".build-"))
    try:
        for name, text in runtime_sources().items():     # the headers the kernels include
            if name.endswith(".h"):
                (tmp / name).write_text(text)
        include = ["-I", str(directory), "-I", str(tmp)]
        commands = [[cc, *config.flags(len(files[name]), is_cold(name, model_name, config),
                                       is_own_file(name, model_name)),
                     *include, "-c", str(directory / name), "-o", str(tmp / (name[:-2] + ".o"))]
                    for name in _compile_order(files, model_name, config)]
        run_all(commands, config.parallel_jobs())
        objects = [Path(c[-1]) for c in commands] + runtime.objects()
        out = tmp / lib.name
        run_all([[cc, *flags, "-shared", *(str(o) for o in objects), "-o", str(out), "-lm"]],
                1)
        sums = write_sidecar(out)
        os.replace(out, lib)
        os.replace(sums, sidecar(lib))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    seconds = time.perf_counter() - start
    log.info("compiled %s in %.1f s: %s", model_name, seconds, lib)
    return Library(lib, True, seconds, key)


def _compile_order(files: dict[str, str], model_name: str, config: BuildConfig) -> list[str]:
    """The C sources, the longest compiles first, so that none ends up alone on one core:
    a byte at -O2 compiles slower than at -O1 or -O0, so by flag set (kernel, then large
    and own-file, then cold flags), then by size, then by name."""
    def order(name: str) -> tuple:
        size = len(files[name])
        if is_cold(name, model_name, config):
            rank = 2
        else:
            rank = int(is_own_file(name, model_name) or size > config.large_source_bytes)
        return rank, -size, name
    return sorted((n for n in files if n.endswith(".c")), key=order)


def is_own_file(file_name: str, model_name: str) -> bool:
    """Is ``file_name`` the translation unit of one kernel (``<model>_kernels_<kernel>.c``)?"""
    return file_name.startswith(f"{model_name}_kernels_") and file_name.endswith(".c")


#: Strict flags the generated C must pass, plus what a loadable shared library needs.
STRICT_SHARED_FLAGS: tuple[str, ...] = (
    "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-shared", "-fPIC",
)


def compile_shared(sources, out_path: Path, flags=STRICT_SHARED_FLAGS,
                   cc: str | None = None) -> Path:
    """Compile ``sources`` in one command into the shared library ``out_path`` (with libm);
    for tests and quick experiments, uncached."""
    run_all([[cc or compiler(), *flags, *(str(s) for s in sources), "-o", str(out_path), "-lm"]],
             1)
    return Path(out_path)
