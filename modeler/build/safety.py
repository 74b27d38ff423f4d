"""The cache's safety rules: a private root, private folders, atomic writes.

Code found in the cache (libraries, kernel modules, runtime objects) runs in this process,
so the root and every folder code is read from must belong to the current user and be
writable by no one else: a library planted there by another local user would run as the
victim. The root and the folders modeler creates in it are made mode 0700 whatever the
umask. Files are written to a temporary file in their own folder, then renamed over the
old one, so a reader sees the old file or the new one, never half of one.
"""
from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

from .errors import CacheError

#: The environment variable naming the cache root.
ENV = "MODELER_CACHE"


def current_uid() -> int:
    """The user the cache must belong to (the effective user)."""
    return os.geteuid()


def owner_uid(st: os.stat_result) -> int:
    """The owner of a file, from its ``os.stat`` result (one place, so tests can simulate
    another user without root)."""
    return st.st_uid


def _user(uid: int) -> str:
    try:
        import pwd

        return f"{pwd.getpwuid(uid).pw_name} (uid {uid})"
    except (ImportError, KeyError):
        return f"uid {uid}"


def _origin(root: Path) -> str:
    """How the user named ``root``: through MODELER_CACHE, or as a cache folder."""
    value = os.environ.get(ENV)
    if value and Path(value) == Path(root):
        return f"{ENV}={value}"
    return f"the cache folder {root}"


def check_private(path: Path, what: str = "cache folder") -> None:
    """Raise CacheError unless ``path`` (if it exists) is a folder of the current user that
    neither group nor others may write."""
    value = os.environ.get(ENV)
    named = f"{what} {path}" + (f" ({ENV})" if value and Path(value) == Path(path) else "")
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise CacheError(f"the {named} cannot be read ({exc.strerror}), set {ENV} to "
                         f"a folder of your own") from None
    if not stat.S_ISDIR(st.st_mode):
        raise CacheError(f"the {named} is not a folder, remove it or set {ENV} to a "
                         f"folder of your own")
    mode, owner, me = stat.S_IMODE(st.st_mode), owner_uid(st), current_uid()
    if owner != me:
        raise CacheError(f"the {named} belongs to {_user(owner)}, not to you "
                         f"({_user(me)}; mode {mode:04o}): code cached there could be "
                         f"another user's, set {ENV} to a folder of your own")
    if mode & (stat.S_IWGRP | stat.S_IWOTH):
        raise CacheError(f"the {named} is writable by group or others (mode "
                         f"{mode:04o}, owner {_user(owner)}): code planted there would run "
                         f"as you, run 'chmod go-w {path}' or set {ENV} to a private folder")


def _mkdir_private(path: Path) -> None:
    """Create the folder ``path`` with mode 0700 whatever the umask (if it is new)."""
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        return
    os.chmod(path, 0o700)


def private_folder(path: Path, what: str = "cache folder") -> Path:
    """``path`` created (mode 0700) if missing and checked by :func:`check_private`."""
    _mkdir_private(Path(path))
    check_private(path, what)
    return Path(path)


def prepare_root(root: Path) -> Path:
    """The cache root ``root``, created with mode 0700 (missing parents too) and checked:
    a folder of the current user, writable by the user and no one else. Raises CacheError
    naming the path (and MODELER_CACHE when it came from there) and what to do."""
    root = Path(root)
    origin = _origin(root)
    try:
        if root.exists() and not root.is_dir():
            raise CacheError(f"{origin} is a file, not a folder, set {ENV} to a folder (it "
                             f"is created if missing)")
        missing = []
        for p in [root, *root.parents]:
            if p.exists():
                break
            missing.append(p)
        for p in reversed(missing):
            _mkdir_private(p)
    except OSError as exc:
        raise CacheError(f"{origin} cannot be created ({exc.strerror}: "
                         f"{exc.filename or root}), set {ENV} to a writable folder of your "
                         f"own") from None
    check_private(root, "cache root")
    if not os.access(root, os.W_OK | os.X_OK):
        raise CacheError(f"{origin} is read-only, set {ENV} to a writable folder of your "
                         f"own")
    return root


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
