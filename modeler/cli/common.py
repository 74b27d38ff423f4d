"""Arguments and error reporting shared by the subcommands."""
from __future__ import annotations

import argparse
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

from ..loader import load_model, load_model_file, parse_model_args, user_code_error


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
    source = getattr(model, "source", None)
    return source.defaults() if source is not None else {}


def load(args):
    return load_model(args.model, parse_model_args(args.model_arg))


def load_source(args):
    """The model file of ``args`` imported, its model not built yet (a cache hit needs none)."""
    return load_model_file(args.model, parse_model_args(args.model_arg))


@contextmanager
def reported_errors():
    """Turn a KeyError (an unknown name: a parameter, a body, an element) into a
    :class:`UserError`, or, raised in the user's model file, into the loader's error naming
    the file and line. :func:`modeler.cli.main` prints every failure (exit code 2 for these)."""
    try:
        yield
    except KeyError as exc:
        user = user_code_error(exc)
        if user is not None:
            raise user from exc
        raise UserError(exc.args[0] if exc.args else repr(exc)) from exc


def _nearest_existing(path: Path) -> Path:
    for folder in (path, *path.parents):
        if folder.exists():
            return folder
    return Path.cwd()


def output_dir(path: Path, option: str) -> Path:
    """The folder ``path`` (given as ``option``), created if missing and checked writable
    before any work, so a long run never ends unable to write; a :class:`UserError` naming
    the option and the path otherwise."""
    path = Path(path)
    base = _nearest_existing(path)
    if not base.is_dir():
        where = "is a file" if base == path else f"is under the file {base}"
        raise UserError(f"{option} {path}: {where}, expected a folder; choose another path")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):   # the probe the real writes would fail
            pass
    except OSError as exc:
        raise UserError(f"{option} {path}: cannot write there ({exc.strerror or exc}); "
                        "choose a writable folder") from None
    return path


def output_file(path: Path, option: str) -> Path:
    """The file ``path`` (given as ``option``) checked before any work: not a folder, its
    folder created and writable, an existing file writable; else a :class:`UserError`."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{option} {path}: is a folder, expected a file name; add a file "
                        "name or choose another path")
    output_dir(path.parent, option)
    if path.exists() and not os.access(path, os.W_OK):
        raise UserError(f"{option} {path}: the file is not writable; choose another path")
    return path


def planned_output_file(path: Path, flag: str) -> None:
    """Refuse, before any work, an output path that is a folder, under a file, or not
    writable, creating nothing (a run creates its missing folders when it starts writing,
    so a bad input after this check leaves no trace). Writability is probed, as the real
    write would find it (a read-only file system stops root too)."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{flag} {path}: is a folder; give a file name (e.g. {path}/results.csv)")
    parent = _nearest_existing(path.parent)
    if not parent.is_dir():
        raise UserError(f"{flag} {path}: {parent} is a file, not a folder; choose another "
                        "path")
    try:
        if path.exists():
            with path.open("a"):           # appends nothing: only asks for write access
                pass
        else:
            with tempfile.TemporaryFile(dir=parent):
                pass
    except OSError as exc:
        where = path if path.exists() else parent
        raise UserError(f"{flag} {path}: {where} is not writable ({exc.strerror or exc}); "
                        "choose another path or fix its permissions") from None
