"""Errors raised for invalid model descriptions."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a model: which element, which field, what was expected."""

    element: str
    field: str
    message: str

    def __str__(self) -> str:
        return f"{self.element}.{self.field}: {self.message}"


class ModelError(ValueError):
    """A model is invalid. ``problems`` lists every problem found, not just the first."""

    def __init__(self, model_name: str, problems: list[Problem]):
        self.model_name = model_name
        self.problems = list(problems)
        lines = [f"model {model_name!r} is invalid ({len(problems)} problem"
                 f"{'s' if len(problems) != 1 else ''}):"]
        lines += [f"  - {p}" for p in problems]
        super().__init__("\n".join(lines))
