"""Errors of the build layer."""
from __future__ import annotations


class CompileError(RuntimeError):
    """The compiler failed or could not run; the message holds the command and its output."""


class CacheError(ValueError):
    """The kernel cache cannot be used safely (another user's or a shared folder, a file, a
    read-only or uncreatable path); the message names the path and what to do."""
