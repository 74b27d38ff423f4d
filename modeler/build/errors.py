"""Errors of the build layer."""
from __future__ import annotations


class CompileError(RuntimeError):
    """The compiler failed or could not run; the message holds the command and its output."""
