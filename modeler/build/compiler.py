"""Compile a model's generated C with the shared runtime into a cached shared library.

Compiler: ``$CC`` (default ``cc``, else ``gcc``). Flags: ``$MODELER_CFLAGS`` (split like a
shell word list) replaces the optimisation flags :data:`DEFAULT_CFLAGS` of the generated
sources (:data:`LARGE_CFLAGS` for those above :data:`LARGE_SOURCE_BYTES`),
``$MODELER_RUNTIME_CFLAGS`` those of the shared runtime (:data:`DEFAULT_RUNTIME_CFLAGS`: it
is small, so it gets -O3, whose vectoriser the sparse LU needs), :data:`COLD_CFLAGS` the
files of kernels only non-default options call; ``-std=c99 -fPIC`` and,
for the link, ``-shared ... -lm`` are always added.
The default flags contract a*b+c into fused multiply-adds (``-ffp-contract=fast``; in
``-std=c99`` mode GCC would not): the flexible Camry's step is ~11 % faster, and the results
differ from unfused ones by round-off only (the C runtime equals the NumPy reference to
1e-6 m on the DLC either way; benchmarks/README.md, tenth round). Set the flag variables
without it for results that do not depend on the CPU's FMA unit. The sources (the kernels
may be split into several files) compile in parallel.

The library is cached next to the generated sources under a key hashing the generated
files, the runtime sources, the compiler identity (``$CC --version``), the flags and, for
``-march=native``, the CPU model: an unchanged model never recompiles. Compiler failures
raise :class:`~modeler.build.errors.CompileError` with the command and output.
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
from modeler.build.errors import CompileError

log = logging.getLogger(__name__)

#: Optimisation flags unless MODELER_CFLAGS is set: -O2 without the four passes that take
#: most of its compile time on long straight-line kernels (partial redundancy elimination,
#: global CSE, code hoisting, value-range propagation; CasADi's code has no redundancy left
#: for them). Measured on the flexible Camry's kernels (gcc 12, stand-alone harness,
#: benchmarks/README.md): dynamics 10.1 -> 8.0 us and constraints 2.3 -> 1.65 us against
#: -O1, the same as full -O2 (which takes 31-35 s to compile them against 10-14 s for -O1 and
#: 12-16 s for these flags). Large chains compile slower than at -O1 (chain N=80's kernels
#: 44 vs 25 s). -march=native makes the dynamics kernel ~20 % faster (the key then includes
#: the CPU). -ffp-contract=fast fuses multiply-adds (round-off changes only; module
#: docstring); nothing reassociates or drops IEEE semantics (no -ffast-math).
DEFAULT_CFLAGS: tuple[str, ...] = ("-O2", "-fno-tree-pre", "-fno-gcse", "-fno-code-hoisting",
                                   "-fno-tree-vrp", "-march=native", "-ffp-contract=fast")
#: Generated sources above this size get :data:`LARGE_CFLAGS` instead (unless MODELER_CFLAGS
#: is set): the Camry's full and simplified Jacobian kernels (17 MB) compiled in 90-135 s with
#: the flags above against ~60 s at -O1 and ran no faster (RTF 0.49-0.54 against 0.47-0.51,
#: bench runs of both). The flexible Camry's default kernels are 2.7 MB, chain N=80's 4.1 MB.
LARGE_SOURCE_BYTES = 8_000_000
LARGE_CFLAGS: tuple[str, ...] = ("-O1", "-march=native", "-ffp-contract=fast")
#: The runtime (sparse LU, assembly): -O3 vectorises the LU's update loops; measured on chain
#: N=20 the step factorisation takes ~25 % less time than at -O1 (benchmarks/README.md).
DEFAULT_RUNTIME_CFLAGS: tuple[str, ...] = ("-O3", "-march=native", "-ffp-contract=fast")
BASE_FLAGS: tuple[str, ...] = ("-std=c99", "-fPIC")
#: Kernels only a non-default runtime option calls (constraints_jac_x: the C term of
#: velocity_constraint="linearised"). In a file of their own (large kernels) they get
#: :data:`COLD_CFLAGS` unless MODELER_CFLAGS is set: the flexible Camry's constraints_jac_x
#: compiles in 0.95 s instead of 4.8 s, the largest share of its first build after the
#: dynamics kernel (the same arithmetic: -O0 reorders nothing either).
COLD_KERNELS: tuple[str, ...] = ("constraints_jac_x",)
COLD_CFLAGS: tuple[str, ...] = ("-O0",)


@dataclass(frozen=True)
class Library:
    """A compiled model library: path, whether this call compiled it, and how long it took."""

    path: Path
    compiled: bool
    seconds: float
    key: str


def compiler() -> str:
    cc = os.environ.get("CC")
    if cc:
        return cc
    return "cc" if shutil.which("cc") else "gcc"


def cflags(size: int = 0, cold: bool = False) -> tuple[str, ...]:
    """Flags of a generated source of ``size`` bytes (``cold``: a file of
    :data:`COLD_KERNELS`)."""
    env = os.environ.get("MODELER_CFLAGS")
    if env is not None:
        return BASE_FLAGS + tuple(shlex.split(env))
    if cold:
        return BASE_FLAGS + COLD_CFLAGS
    return BASE_FLAGS + (LARGE_CFLAGS if size > LARGE_SOURCE_BYTES else DEFAULT_CFLAGS)


def is_cold(file_name: str, model_name: str) -> bool:
    """Is ``file_name`` the own file of one of :data:`COLD_KERNELS`?"""
    from modeler.codegen.backends.c.printer import own_file

    return file_name in {own_file(model_name, k) for k in COLD_KERNELS}


def runtime_cflags() -> tuple[str, ...]:
    env = os.environ.get("MODELER_RUNTIME_CFLAGS")
    extra = tuple(shlex.split(env)) if env is not None else DEFAULT_RUNTIME_CFLAGS
    return BASE_FLAGS + extra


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


def all_flags() -> tuple[str, ...]:
    """Every flag set a build uses (default, large, cold and runtime sources), in one tuple."""
    return (cflags() + ("--large",) + cflags(LARGE_SOURCE_BYTES + 1) + ("--cold",)
            + cflags(cold=True) + ("--runtime",) + runtime_cflags())


def toolchain_identity(cc: str | None = None, flags: tuple[str, ...] | None = None) -> str:
    """What besides the sources decides the library's bytes: the compiler's ``--version``,
    the flags and, with -march=native, the CPU model."""
    cc, flags = cc or compiler(), flags if flags is not None else all_flags()
    ident = compiler_identity(cc) + "\0" + "\0".join(flags)
    if any("native" in f for f in flags):
        ident += "\0" + _cpu()
    return ident


def build_key(files: dict[str, str], cc: str, flags: tuple[str, ...]) -> str:
    h = hashlib.sha256()
    for group in (files, runtime_sources()):
        for name in sorted(group):
            h.update(name.encode() + b"\0" + group[name].encode() + b"\0")
    h.update(toolchain_identity(cc, flags).encode())
    return h.hexdigest()


def jobs() -> int:
    """Parallel compiler processes: ``$MODELER_JOBS``, default the number of CPUs."""
    env = os.environ.get("MODELER_JOBS")
    return max(1, int(env)) if env else max(1, os.cpu_count() or 1)


def _run_all(commands: list[list[str]]) -> None:
    """Run compiler commands, at most jobs() at a time (the next starts when any finishes);
    raise CompileError listing every failure with its command and output."""
    pending, running, failures = list(commands), [], []
    limit = jobs()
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


def _digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def build_library(directory: Path, model_name: str, files: dict[str, str]) -> Library:
    """The shared library of ``model_name`` whose generated ``files`` are in ``directory``."""
    cc, flags, rt_flags = compiler(), cflags(), runtime_cflags()
    key = build_key(files, cc, all_flags())
    lib = Path(directory) / f"lib{model_name}_{key[:16]}.so"
    checksum = lib.with_name(lib.name + ".sha256")
    if lib.is_file():
        if checksum.is_file() and checksum.read_text().strip() == _digest(lib):
            log.info("C library of %s cached: %s", model_name, lib)
            return Library(lib, False, 0.0, key)
        # a truncated or replaced library would crash the process that loads it
        log.warning("cached C library %s does not match its checksum: rebuilding", lib)
    start = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(dir=directory, prefix=".build-"))
    try:
        for name, text in runtime_sources().items():
            (tmp / name).write_text(text)
        sources = sorted(Path(directory) / n for n in files if n.endswith(".c"))
        rt_sources = sorted(tmp / n for n in runtime_sources() if n.endswith(".c"))
        include = ["-I", str(directory), "-I", str(tmp)]
        # largest first, so the long compiles start early on the cores
        sources.sort(key=lambda s: -len(files[s.name]))
        objects = [tmp / (s.stem + ".o") for s in sources + rt_sources]
        _run_all([[cc, *(rt_flags if s in rt_sources
                         else cflags(len(files[s.name]), is_cold(s.name, model_name))),
                   *include, "-c", str(s), "-o", str(o)]
                  for s, o in zip(sources + rt_sources, objects)])
        out = tmp / lib.name
        _run_all([[cc, *flags, "-shared", *(str(o) for o in objects), "-o", str(out), "-lm"]])
        (tmp / checksum.name).write_text(_digest(out) + "\n")
        os.replace(out, lib)
        os.replace(tmp / checksum.name, checksum)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    seconds = time.perf_counter() - start
    log.info("compiled %s in %.1f s: %s", model_name, seconds, lib)
    return Library(lib, True, seconds, key)


#: Strict flags the generated C must pass, plus what a loadable shared library needs.
STRICT_SHARED_FLAGS: tuple[str, ...] = (
    "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-shared", "-fPIC",
)


def compile_shared(sources, out_path: Path, flags=STRICT_SHARED_FLAGS,
                   cc: str | None = None) -> Path:
    """Compile ``sources`` in one command into the shared library ``out_path`` (with libm);
    for tests and quick experiments, uncached."""
    _run_all([[cc or compiler(), *flags, *(str(s) for s in sources), "-o", str(out_path), "-lm"]])
    return Path(out_path)
