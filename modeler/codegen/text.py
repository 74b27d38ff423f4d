"""Small text-layout helpers shared by the printers."""
from __future__ import annotations


def pack(items: list[str], indent: str, width: int = 88) -> list[str]:
    """Lay out ``items`` comma-separated on lines of at most ``width`` characters, each line
    starting with ``indent``; every line but the last ends with a comma."""
    lines: list[str] = []
    line = ""
    for item in items:
        candidate = item if not line else f"{line}, {item}"
        if line and len(indent) + len(candidate) + 1 > width:
            lines.append(f"{indent}{line},")
            line = item
        else:
            line = candidate
    if line:
        lines.append(indent + line)
    return lines
