"""Small text-layout helpers shared by the printers."""
from __future__ import annotations


def pack(items: list[str], indent: str, width: int = 88, sep: str = ", ") -> list[str]:
    """Lay out ``items`` greedily on lines of at most ``width`` characters, each starting with
    ``indent``; every line but the last ends with ``sep`` stripped of trailing blanks."""
    lines: list[str] = []
    line = ""
    for item in items:
        candidate = item if not line else line + sep + item
        if line and len(indent) + len(candidate) + len(sep.rstrip()) > width:
            lines.append(indent + line + sep.rstrip())
            line = item
        else:
            line = candidate
    if line:
        lines.append(indent + line)
    return lines
