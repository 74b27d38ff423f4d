"""The ``modeler`` command line: info, generate, simulate, sid."""
from __future__ import annotations

import argparse
import importlib
import logging
import sys

from .. import __version__
from . import cache, generate, info, simulate

#: Command groups whose modules are heavy to import: imported only when their command runs
#: (a one-line placeholder lists them in ``modeler --help`` otherwise).
LAZY = {"sid": ("modeler.flex.cli", "flexible-body SID files (build from FE, inspect)"),
        "audit": ("modeler.audit.cli", "check every element's analytic Jacobians (AD, finite "
                  "differences, SymPy) and the cost of the simplified Jacobian")}


def _command(argv: list[str]) -> str | None:
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="modeler",
        description="Symbolic multibody models to generated C and NumPy real-time kernels.")
    parser.add_argument("--version", action="version", version=f"modeler {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in (info, generate, simulate, cache):
        module.add_parser(sub)
    wanted = _command(sys.argv[1:] if argv is None else argv)
    for name, (module_name, help_text) in LAZY.items():
        if name == wanted:
            importlib.import_module(module_name).add_parser(sub)
        else:
            sub.add_parser(name, help=help_text, add_help=False)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    run = getattr(args, "run", None) or args.func
    return int(run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
