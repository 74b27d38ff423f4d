"""The ``modeler`` command line: info, generate, simulate, sid."""
from __future__ import annotations

import argparse
import importlib
import logging
import sys

from .. import __version__
from . import generate, info, simulate


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="modeler",
        description="Symbolic multibody models to generated C and NumPy real-time kernels.")
    parser.add_argument("--version", action="version", version=f"modeler {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in (info, generate, simulate):
        module.add_parser(sub)
    for optional in ("modeler.flex.cli", "modeler.audit.cli"):
        try:
            module = importlib.import_module(optional)
        except ModuleNotFoundError as exc:  # part not present in this checkout
            if exc.name is None or not optional.startswith(exc.name):
                raise
            continue
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    run = getattr(args, "run", None) or args.func
    return int(run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
