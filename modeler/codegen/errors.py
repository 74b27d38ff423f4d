"""The one exception type of the code generation layer."""
from __future__ import annotations


class CodegenError(RuntimeError):
    """Code generation failed; the message names the model or kernel and what went wrong."""
