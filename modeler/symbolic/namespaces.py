"""Attribute/item access to symbolic parameters and inputs inside user callables."""
from __future__ import annotations


class Namespace:
    """``ns.name`` or ``ns["name"]``; with a ``prefix`` local names are tried first
    (``p.k`` inside element ``strut`` resolves ``strut.k``)."""

    def __init__(self, values: dict, what: str, prefix: str = ""):
        self._values = values
        self._what = what
        self._prefix = prefix

    def __getitem__(self, name: str):
        if self._prefix and f"{self._prefix}.{name}" in self._values:
            return self._values[f"{self._prefix}.{name}"]
        if name in self._values:
            return self._values[name]
        scope = f" (element {self._prefix!r})" if self._prefix else ""
        raise KeyError(f"unknown {self._what} {name!r}{scope}; known: "
                       f"{', '.join(sorted(self._values)) or 'none'}")

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            return self[name]
        except KeyError as exc:
            raise AttributeError(str(exc)) from None

    def local(self, prefix: str) -> "Namespace":
        return Namespace(self._values, self._what, prefix)
