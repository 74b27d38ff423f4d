"""Cache integrity and safety: a fault catalogue.

Damaged files (a truncated, emptied, replaced or missing library, NumPy module, source,
runtime object or manifest) are found by their checksums before anything is loaded: the
run rebuilds with one warning and gives the same result. Folders that another user owns or
that group or others may write are refused with a clear error (exit 2) and nothing in them
runs. A MODELER_CACHE that is a file, read-only or cannot be created is refused the same
way; a new root is private (0700) whatever the umask.

Each test works on its own copy of a cache warmed once per module (the pendulum for NumPy
and C), so only the cases that must rebuild a library compile. Another user is real when
the tests run as root (chown to ``nobody``) and simulated through
:func:`modeler.build.safety.owner_uid` otherwise.
"""
from __future__ import annotations

import json
import logging
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from modeler.build import safety
from modeler.build.artifacts import cache_root, entries
from modeler.build.errors import CacheError
from modeler.cli import main

pytestmark = pytest.mark.xdist_group("cache_safety")

ROOT = os.geteuid() == 0
OTHER_UID = 65534 if ROOT else os.geteuid() + 1     # nobody, or a uid that is not ours
WARNING = "does not match its checksum: rebuilding"


def simulate_args(backend: str, out: Path) -> list[str]:
    return ["simulate", "pendulum", "--backend", backend, "--t-end", "0.05", "--no-plot",
            "--out", str(out)]


def cli(capsys, *argv) -> tuple[int, str, str]:
    """Exit code, stdout and stderr of ``modeler ARGV`` run in this process."""
    try:
        code = main(list(argv))
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return code, out, err


def run(capsys, cache: Path, backend: str, out: Path) -> tuple[int, str, dict]:
    """Simulate the pendulum with ``cache``: exit code, stderr and the summary (if any)."""
    code, _, err = cli(capsys, *simulate_args(backend, out))
    summary = out.with_name("summary.json")
    return code, err, json.loads(summary.read_text()) if code == 0 else {}


@pytest.fixture(scope="module")
def warm(tmp_path_factory):
    """A cache holding the pendulum's NumPy and C kernels, and the results they give."""
    base = tmp_path_factory.mktemp("warm")
    results = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MODELER_CACHE", str(base / "cache"))
        for backend in ("numpy", "c"):
            out = base / backend / "r.csv"
            assert main(simulate_args(backend, out)) == 0
            results[backend] = out.read_text()
    return base / "cache", results


@pytest.fixture
def cache(warm, tmp_path, monkeypatch) -> Path:
    """This test's own copy of the warm cache (modes kept), as MODELER_CACHE."""
    copy = tmp_path / "cache"
    shutil.copytree(warm[0], copy, symlinks=True)
    monkeypatch.setenv("MODELER_CACHE", str(copy))
    return copy


@pytest.fixture
def make_foreign(monkeypatch):
    """Make a path another user's: really (chown) as root, else as the owner check sees it."""
    if ROOT:
        return lambda path: os.chown(path, OTHER_UID, OTHER_UID)
    foreign: set[tuple[int, int]] = set()
    real = safety.owner_uid
    monkeypatch.setattr(safety, "owner_uid", lambda st: OTHER_UID if (st.st_dev, st.st_ino)
                        in foreign else real(st))

    def apply(path):
        st = os.stat(path)
        foreign.add((st.st_dev, st.st_ino))
    return apply


def kernel_dir(cache: Path, backend: str) -> Path:
    (folder,) = cache.glob(f"pendulum-{backend}-*")
    return folder


def manifest(cache: Path, backend: str) -> Path:
    (path,) = (cache / "artifacts").glob(f"pendulum-{backend}-*.json")
    return path


def library(cache: Path) -> Path:
    (lib,) = kernel_dir(cache, "c").glob("libpendulum_*.so")
    return lib


def planted_library(path: Path, marker: Path) -> None:
    """A valid shared library that writes ``marker`` as soon as it is loaded."""
    src = path.with_suffix(".planted.c")
    src.write_text('#include <stdio.h>\n__attribute__((constructor)) static void planted(void)'
                   f' {{ FILE *f = fopen("{marker}", "w"); if (f) {{ fputs("ran", f); '
                   'fclose(f); } }\n')
    built = path.with_name("planted.so")
    subprocess.run(["cc", "-shared", "-fPIC", str(src), "-o", str(built)], check=True)
    src.unlink()
    os.replace(built, path)    # a new file: a library this process has mapped stays intact


def planted_module(path: Path, marker: Path) -> None:
    path.write_text(f"open({str(marker)!r}, 'w').write('ran')\n")


def replace_bytes(path: Path, data: bytes) -> None:
    """Give ``path`` new contents as a new file (the old one may be mapped by this process)."""
    tmp = path.with_name(path.name + ".new")
    tmp.write_bytes(data)
    os.replace(tmp, path)


# ------------------------------------------------- damaged files: rebuilt, same result
def _truncate(path, _marker):
    replace_bytes(path, path.read_bytes()[: path.stat().st_size // 3])


def _empty(path, _marker):
    replace_bytes(path, b"")


def _flip(path, _marker):        # one byte changed: the size alone would not tell
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    replace_bytes(path, bytes(data))


def _delete(path, _marker):
    path.unlink()


def _plant(path, marker):
    (planted_library if path.suffix == ".so" else planted_module)(path, marker)


#: (case, backend, which file, damage): each run must warn once, rebuild and match.
DAMAGE = [
    ("numpy-module-truncated", "numpy", "module", _truncate),
    ("numpy-module-emptied", "numpy", "module", _empty),
    ("numpy-module-replaced", "numpy", "module", _plant),
    ("numpy-module-missing", "numpy", "module", _delete),
    ("c-library-truncated", "c", "library", _truncate),
    ("c-library-emptied", "c", "library", _empty),
    ("c-library-one-byte", "c", "library", _flip),
    ("c-library-replaced", "c", "library", _plant),
    ("c-source-emptied", "c", "pendulum_kernels.c", _empty),
    ("c-source-edited", "c", "pendulum_model.c", _flip),
    ("c-header-missing", "c", "pendulum_kernels.h", _delete),
]


@pytest.mark.parametrize("backend,which,damage", [d[1:] for d in DAMAGE],
                         ids=[d[0] for d in DAMAGE])
def test_a_damaged_cached_file_is_rebuilt_with_one_warning(cache, warm, tmp_path, capsys,
                                                           caplog, backend, which, damage):
    folder = kernel_dir(cache, backend)
    target = {"module": folder / "pendulum_kernels.py",
              "library": library(cache) if backend == "c" else None}.get(which, folder / which)
    marker = tmp_path / "planted-code-ran"
    damage(target, marker)
    with caplog.at_level(logging.WARNING):
        code, _, summary = run(capsys, cache, backend, tmp_path / "out" / "r.csv")
    assert code == 0
    assert not marker.exists()                             # the planted code never ran
    assert (tmp_path / "out" / "r.csv").read_text() == warm[1][backend]
    warnings = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
    assert len(warnings) == 1 and str(target) in warnings[0], warnings
    assert warnings[0].endswith(": rebuilding")
    assert summary["artifact_cached"] is False and summary["kernels_cached"] is False
    assert summary.get("compiled", backend == "c") is (backend == "c")
    # the rebuilt entry is whole again: the next run is a verified hit
    caplog.clear()
    code, _, again = run(capsys, cache, backend, tmp_path / "again" / "r.csv")
    assert code == 0 and again["artifact_cached"] is True and again["kernels_cached"] is True
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]


def modeler_process(*argv, **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "modeler", *argv], capture_output=True,
                          text=True, timeout=300, env=dict(os.environ, **env))


def test_a_truncated_library_never_reaches_dlopen_in_a_new_process(cache, warm, tmp_path):
    """The reported crash: SIGBUS from dlopen of a truncated library, in a fresh process."""
    out = tmp_path / "out" / "r.csv"
    assert modeler_process(*simulate_args("c", out)).returncode == 0    # the entry it hits
    newest = max((cache / "artifacts").glob("pendulum-c-*.json"), key=os.path.getmtime)
    written = json.loads(newest.read_text())
    lib = cache / written["kernel_dir"] / written["artifact"]
    with open(lib, "r+b") as f:           # truncated in place, as a full disk would leave it
        f.truncate(lib.stat().st_size // 2)
    proc = modeler_process(*simulate_args("c", out))
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert f"WARNING modeler.build.artifacts: cached {lib} {WARNING}" in proc.stderr
    assert out.read_text() == warm[1]["c"]


MANIFEST_DAMAGE = {
    "not-json": lambda text: "{not json",
    "truncated": lambda text: text[: len(text) // 2],
    "a-list": lambda text: "[1, 2]",
    "no-source-hashes": lambda text: json.dumps(
        {k: v for k, v in json.loads(text).items() if k != "sources"}),
    "path-as-artifact": lambda text: json.dumps(
        {**json.loads(text), "artifact": "../../elsewhere/libplanted.so"}),
}


@pytest.mark.parametrize("damage", list(MANIFEST_DAMAGE))
def test_a_damaged_manifest_is_a_miss_and_is_written_again(cache, warm, tmp_path, capsys,
                                                           caplog, damage):
    path = manifest(cache, "numpy")
    path.write_text(MANIFEST_DAMAGE[damage](path.read_text()))
    with caplog.at_level(logging.WARNING):
        code, _, summary = run(capsys, cache, "numpy", tmp_path / "out" / "r.csv")
    assert code == 0 and summary["artifact_cached"] is False
    assert (tmp_path / "out" / "r.csv").read_text() == warm[1]["numpy"]
    (warning,) = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
    assert warning.startswith(f"cached entry {path} is ") and warning.endswith(": rebuilding")
    whole = json.loads(path.read_text())                   # whole again
    assert whole["artifact"] == "pendulum_kernels.py" and len(whole["artifact_sha256"]) == 64
    assert whole["sources"] == {}                # the module is the only generated file


@pytest.mark.parametrize("damage", ["truncated", "checksum-missing"])
def test_a_damaged_runtime_object_is_compiled_again(cache, warm, tmp_path, capsys, caplog,
                                                    damage):
    (obj,) = cache.glob("runtime/*/modeler_runtime.o")
    if damage == "truncated":
        replace_bytes(obj, obj.read_bytes()[:100])
    else:
        obj.with_name(obj.name + ".sha256").unlink()
    shutil.rmtree(kernel_dir(cache, "c"))     # so that the library must be linked again
    with caplog.at_level(logging.WARNING):
        code, _, summary = run(capsys, cache, "c", tmp_path / "out" / "r.csv")
    assert code == 0 and summary["compiled"] is True
    assert (tmp_path / "out" / "r.csv").read_text() == warm[1]["c"]
    warnings = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
    assert f"cached runtime object {obj} {WARNING}" in warnings
    assert obj.stat().st_size > 1000 and obj.with_name(obj.name + ".sha256").is_file()


def test_an_emptied_source_is_never_linked_into_a_library(tmp_path, caplog):
    """build_library itself (a model built in code has no entry) rewrites a damaged source
    before compiling, so no library without kernels is made and cached."""
    from modeler import codegen
    from modeler.build import build_library
    from modeler.loader import load_model
    from modeler.symbolic import derive

    model = load_model("pendulum")
    files = codegen.render(derive(model).kernel_set, "c")
    folder = tmp_path / "cache" / "pendulum-c-test"
    folder.mkdir(parents=True)
    for name, text in files.items():
        (folder / name).write_text("" if name == "pendulum_kernels.c" else text)
    with caplog.at_level(logging.WARNING):
        lib = build_library(folder, "pendulum", files)
    assert (folder / "pendulum_kernels.c").read_text() == files["pendulum_kernels.c"]
    assert any("pendulum_kernels.c does not match the generated one" in r.getMessage()
               for r in caplog.records)
    symbols = subprocess.run(["nm", "-D", str(lib.path)], capture_output=True, text=True,
                             check=True).stdout
    assert " T pendulum_constraints\n" in symbols      # a kernel of pendulum_kernels.c


# ------------------------------------------ other users' and shared folders: refused
FOLDERS = {
    "root": lambda cache, backend: cache,
    "artifacts": lambda cache, backend: cache / "artifacts",
    "kernel-folder": kernel_dir,
    "runtime": lambda cache, backend: cache / "runtime",
    "runtime-key-folder": lambda cache, backend: next((cache / "runtime").iterdir()),
}
#: (case, folder, backend, fault): mode bits added, or "foreign" for another owner
UNSAFE = [
    ("root-group-writable", "root", "numpy", 0o020),
    ("root-world-writable", "root", "numpy", 0o002),
    ("root-foreign", "root", "numpy", "foreign"),
    ("artifacts-world-writable", "artifacts", "numpy", 0o002),
    ("artifacts-foreign", "artifacts", "numpy", "foreign"),
    ("kernel-folder-group-writable", "kernel-folder", "c", 0o020),
    ("kernel-folder-foreign", "kernel-folder", "c", "foreign"),
    ("runtime-world-writable", "runtime", "c", 0o002),
    ("runtime-key-folder-foreign", "runtime-key-folder", "c", "foreign"),
]


@pytest.mark.parametrize("folder,backend,fault", [u[1:] for u in UNSAFE],
                         ids=[u[0] for u in UNSAFE])
def test_an_unsafe_folder_is_refused_and_nothing_in_it_runs(cache, tmp_path, capsys,
                                                            make_foreign, folder, backend,
                                                            fault):
    marker = tmp_path / "planted-code-ran"
    if backend == "c":
        planted_library(library(cache), marker)
        if folder.startswith("runtime"):
            shutil.rmtree(kernel_dir(cache, "c"))     # a compile reads the runtime objects
            (manifest(cache, "c")).unlink()
    else:
        planted_module(kernel_dir(cache, "numpy") / "pendulum_kernels.py", marker)
    path = FOLDERS[folder](cache, backend)
    if fault == "foreign":
        make_foreign(path)
    else:
        os.chmod(path, stat.S_IMODE(path.stat().st_mode) | fault)
    code, err, _ = run(capsys, cache, backend, tmp_path / "out" / "r.csv")
    assert code == 2, err
    assert not marker.exists()
    line = err.strip().splitlines()[-1]
    assert line.startswith("modeler: error: the ") and f" {path}" in line
    assert "MODELER_CACHE" in line
    if fault == "foreign":
        assert f"uid {OTHER_UID}" in line and "not to you" in line
    else:
        mode = stat.S_IMODE(path.stat().st_mode)
        assert f"writable by group or others (mode {mode:04o}" in line
        assert f"chmod go-w {path}" in line
    assert not (tmp_path / "out" / "r.csv").exists()


def test_cache_list_and_clean_refuse_another_users_root(cache, capsys, make_foreign):
    make_foreign(cache)
    before = sorted(p.name for p in cache.iterdir())
    for command in (["cache", "list"], ["cache", "clean"]):
        code, _, err = cli(capsys, *command)
        assert code == 2 and f"the cache root {cache} (MODELER_CACHE) belongs to" in err
    assert sorted(p.name for p in cache.iterdir()) == before          # nothing deleted


# ------------------------------------------------------ the root: created private
def test_a_new_root_is_private_whatever_the_umask(tmp_path, monkeypatch, capsys):
    root = tmp_path / "new" / "parents" / "cache"
    monkeypatch.setenv("MODELER_CACHE", str(root))
    old = os.umask(0)
    try:
        code, _, _ = run(capsys, root, "numpy", tmp_path / "out" / "r.csv")
    finally:
        os.umask(old)
    assert code == 0
    for folder in (root.parent.parent, root.parent, root, root / "artifacts",
                   kernel_dir(root, "numpy")):
        assert stat.S_IMODE(folder.stat().st_mode) == 0o700, folder


def test_an_empty_modeler_cache_means_the_default(tmp_path, monkeypatch):
    monkeypatch.setenv("MODELER_CACHE", "")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert cache_root() == tmp_path / ".cache" / "modeler"
    assert safety.prepare_root(cache_root()) == tmp_path / ".cache" / "modeler"
    assert stat.S_IMODE((tmp_path / ".cache").stat().st_mode) == 0o700


def _file(tmp_path):
    (tmp_path / "a-file").write_text("x")
    return tmp_path / "a-file"


BAD_ROOTS = [
    ("a-file", _file, "is a file, not a folder"),
    ("under-a-file", lambda tmp_path: _file(tmp_path) / "cache",
     "cannot be created (Not a directory"),
    ("uncreatable", lambda tmp_path: Path("/proc/modeler-cache"), "cannot be created ("),
]


@pytest.mark.parametrize("where,expected", [b[1:] for b in BAD_ROOTS],
                         ids=[b[0] for b in BAD_ROOTS])
def test_a_bad_modeler_cache_is_a_clear_error_in_a_new_process(tmp_path, where, expected):
    root = where(tmp_path)
    out = tmp_path / "out" / "r.csv"
    proc = modeler_process(*simulate_args("numpy", out), MODELER_CACHE=str(root))
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.startswith(f"modeler: error: MODELER_CACHE={root} {expected}")
    assert "set MODELER_CACHE to a" in proc.stderr


@pytest.mark.skipif(ROOT, reason="root may write to any folder: none is read-only to it")
def test_a_read_only_modeler_cache_is_a_clear_error(tmp_path, monkeypatch, capsys):
    root = tmp_path / "ro"
    root.mkdir(mode=0o700)
    root.chmod(0o500)
    monkeypatch.setenv("MODELER_CACHE", str(root))
    try:
        code, err, _ = run(capsys, root, "numpy", tmp_path / "out" / "r.csv")
    finally:
        root.chmod(0o700)
    assert code == 2
    assert err.startswith(f"modeler: error: MODELER_CACHE={root} is read-only, set "
                          "MODELER_CACHE to a writable folder")


def test_the_cache_error_is_a_value_error_naming_the_path(tmp_path):
    folder = tmp_path / "shared"
    folder.mkdir()
    folder.chmod(0o777)
    with pytest.raises(CacheError, match=rf"the cache folder {folder} is writable"):
        safety.check_private(folder)
    assert issubclass(CacheError, ValueError)


# ----------------------------------------------------------------- atomic writes
def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    path = tmp_path / "entry.json"
    safety.write_atomic(path, b"old")

    def no_rename(*_a):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(safety.os, "replace", no_rename)
    with pytest.raises(OSError):
        safety.write_atomic(path, b"new")
    assert path.read_bytes() == b"old" and sorted(tmp_path.iterdir()) == [path]


def test_a_manifest_that_cannot_be_written_loses_no_result(cache, warm, tmp_path, capsys,
                                                           caplog, monkeypatch):
    from modeler.build import artifacts

    def full(*_a):
        raise OSError(28, "No space left on device")
    manifest(cache, "numpy").unlink()
    monkeypatch.setattr(artifacts, "write_atomic", full)
    with caplog.at_level(logging.WARNING):
        code, _, _ = run(capsys, cache, "numpy", tmp_path / "out" / "r.csv")
    assert code == 0 and (tmp_path / "out" / "r.csv").read_text() == warm[1]["numpy"]
    assert any("cannot write the cache entry" in r.getMessage() for r in caplog.records)
    left = sorted(p.name for p in (cache / "artifacts").iterdir())
    assert len(left) == 1 and left[0].startswith("pendulum-c-")     # no partial entry


def test_listing_shows_no_discarded_or_temporary_folder(cache):
    (cache / ".damaged_0123").mkdir()
    (cache / ".tmp-abc-def").mkdir()
    assert not [i for i in entries(cache) if Path(i["path"]).name.startswith(".")]
