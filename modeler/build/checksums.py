"""SHA-256 of cached files and their ``<file>.sha256`` sidecars: one definition for the
libraries, the shared runtime's objects and the artifact entries."""
from __future__ import annotations

import hashlib
from pathlib import Path


def file_digest(path: Path) -> str:
    """SHA-256 (hex) of a file's bytes, read in blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def sidecar(path: Path) -> Path:
    return Path(path).with_name(Path(path).name + ".sha256")


def write_sidecar(path: Path) -> Path:
    """Write ``path``'s checksum beside it; returns the sidecar's path."""
    out = sidecar(path)
    out.write_text(file_digest(path) + "\n")
    return out


def matches_sidecar(path: Path) -> bool | None:
    """Does ``path`` match its sidecar? None if the file is not there at all; False if it
    or the sidecar is unreadable or they differ."""
    try:
        digest = file_digest(path)
    except FileNotFoundError:
        return None
    except OSError:
        return False
    try:
        return sidecar(path).read_text().strip() == digest
    except OSError:
        return False
