"""Arguments and error reporting shared by the subcommands."""
from __future__ import annotations

import argparse
import sys
from contextlib import contextmanager

from ..loader import ModelLoadError, load_model, load_model_file, parse_model_args
from ..model.errors import ModelError


def add_model_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("model", metavar="MODEL",
                   help="path to a model file, or the name of a model in models/")
    p.add_argument("--model-arg", action="append", default=[], metavar="KEY=VALUE",
                   help="structural argument of the model function (repeatable), e.g. n=20")


def add_set_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="parameter value (repeatable); needs no regeneration")


def parse_sets(pairs: list[str]) -> dict[str, float]:
    out = {}
    for pair in pairs:
        name, sep, value = pair.partition("=")
        try:
            if not sep:
                raise ValueError
            out[name.strip()] = float(value)
        except ValueError:
            raise UserError(f"--set {pair!r}: expected NAME=NUMBER") from None
    return out


class UserError(Exception):
    """A problem with what the user asked for; printed without a traceback."""


def model_defaults(model) -> dict:
    """The model file's ``simulation_defaults(args)`` (t_end, static_start, jacobian,
    parameters, runtime: RuntimeOptions fields such as velocity_iterations), or {} without
    that hook."""
    hooks = getattr(model, "source_module", None)
    if hooks is None or not hasattr(hooks, "simulation_defaults"):
        return {}
    return hooks.simulation_defaults(model.source_args)


def load(args):
    return load_model(args.model, parse_model_args(args.model_arg))


def load_source(args):
    """The model file of ``args`` imported, its model not built yet (a cache hit needs none)."""
    return load_model_file(args.model, parse_model_args(args.model_arg))


@contextmanager
def reported_errors():
    """Turn expected failures into a message on stderr and exit code 2."""
    try:
        yield
    except (UserError, ModelLoadError, ModelError, KeyError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"modeler: error: {msg}", file=sys.stderr)
        raise SystemExit(2) from None
