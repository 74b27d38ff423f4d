"""Finding and loading model files.

A model file is a Python file with a function ``model(**args) -> Model``. MODEL on the
command line is a path to such a file, or the name of a shipped model (``models/NAME.py`` or
``models/NAME/model.py`` of the source tree, installed as ``modeler.models``);
``MODELER_MODELS`` may name further folders (separated by ``os.pathsep``), searched first.
"""
from __future__ import annotations

import hashlib
import importlib.util
import inspect
import numbers
import os
import sys
import sysconfig
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

from . import resources
from .model import Model


class ModelLoadError(ValueError):
    """A model file cannot be found, imported or run. ``path``, ``line`` and ``function``
    name where in the user's file it failed (None when not known)."""

    def __init__(self, message: str, path: Path | None = None, line: int | None = None,
                 function: str | None = None):
        super().__init__(message)
        self.path, self.line, self.function = path, line, function


#: Resolved paths of the model files loaded in this process and of their own modules: a
#: traceback frame in one of them is the user's code (:func:`user_code_error`).
_USER_FILES: set[str] = set()


def _shown(path: str | Path) -> str:
    """``path`` relative to the current directory when it is under it, else as it is."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _describe(exc: BaseException) -> str:
    """The exception as a user reads it: modeler's own errors by their message, others
    (the user's code, Python's) with their type."""
    if isinstance(exc, SyntaxError):
        return f"SyntaxError: {exc.msg}"
    if isinstance(exc, SystemExit):
        return f"the model file called sys.exit({exc.code!r})"
    if type(exc).__module__.startswith("modeler"):
        return str(exc)
    text = str(exc)
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _user_frames(exc: BaseException) -> list:
    """The traceback frames in the user's files of ``exc``, else of the exception it was
    raised from (modeler's errors wrap the user's: a force law's KeyError in a LawError)."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        frames = [f for f in traceback.extract_tb(exc.__traceback__)
                  if os.path.realpath(f.filename) in _USER_FILES]
        if frames:
            return frames
        exc = exc.__cause__ if exc.__cause__ is not None else (
            None if exc.__suppress_context__ else exc.__context__)
    return []


def user_code_error(exc: BaseException, fallback: Path | None = None,
                    function: str | None = None) -> ModelLoadError | None:
    """``exc`` as a :class:`ModelLoadError` naming the file, line and function of the last
    traceback frame in a loaded model file (or its own modules); at ``fallback`` (with
    ``function``) when no frame is; None when neither."""
    if isinstance(exc, ModelLoadError):
        return exc
    frames = _user_frames(exc)
    if isinstance(exc, SyntaxError) and exc.filename and exc.lineno:
        path, line, name = Path(exc.filename), exc.lineno, None
    elif frames:
        path, line, name = Path(frames[-1].filename), frames[-1].lineno, frames[-1].name
    elif fallback is not None:
        path, line, name = fallback, None, function
    else:
        return None
    where = _shown(path) + (f" line {line}" if line else "")
    if name:
        where += f" in {name}" + ("" if name.startswith("<") else "()")
    return ModelLoadError(f"{where}: {_describe(exc)}", path, line, name)


def model_dirs() -> list[Path]:
    extra = [Path(p) for p in os.environ.get("MODELER_MODELS", "").split(os.pathsep) if p]
    return extra + [resources.models_dir()]


def find_model_file(ref: str) -> Path:
    path = Path(ref)
    if path.suffix == ".py" or path.exists():
        if path.is_dir():
            path = path / "model.py"
        if not path.is_file():
            raise ModelLoadError(f"model file {ref!r} not found")
        return path.resolve()
    for folder in model_dirs():
        for candidate in (folder / f"{ref}.py", folder / ref / "model.py"):
            if candidate.is_file():
                return candidate.resolve()
    names = sorted(shipped_models())
    raise ModelLoadError(f"unknown model {ref!r}: not a file and not one of "
                         f"{', '.join(names) or 'no shipped models'}")


def shipped_models() -> list[str]:
    out = []
    for folder in model_dirs():
        if folder.is_dir():
            out += [p.stem for p in folder.glob("*.py") if not p.name.startswith("_")]
            out += [p.parent.name for p in folder.glob("*/model.py")]
    return sorted(set(out))


def parse_model_args(pairs: list[str]) -> dict[str, str]:
    out = {}
    for pair in pairs or []:
        if "=" not in pair:
            raise ModelLoadError(f"--model-arg {pair!r}: expected KEY=VALUE")
        key, value = pair.split("=", 1)
        out[key.strip()] = value.strip()
    return out


def _coerce(value: str, default, annotation):
    kind = annotation if annotation is not inspect.Parameter.empty else type(default)
    if kind in ("bool", bool) or isinstance(default, bool):
        if value.lower() in ("1", "true", "yes", "on"):
            return True
        if value.lower() in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"expected true or false, got {value!r}")
    if kind in ("int", int):
        return int(value)
    if kind in ("float", float):
        return float(value)
    return value


#: Files read while a model file loads, while :func:`_reads` is active (None: not tracking).
_READS: list[str] | None = None
_HOOKED = False


def _audit(event: str, args) -> None:
    if _READS is not None and event == "open" and isinstance(args[0], (str, bytes, os.PathLike)):
        mode = args[1] if len(args) > 1 and isinstance(args[1], str) else "r"
        if "w" not in mode and "a" not in mode and "x" not in mode:
            _READS.append(os.fsdecode(args[0]))


class _reads:
    """Collect the paths of files opened for reading in the block (audit hook: every
    ``open`` of Python code, NumPy's included); nests."""

    def __enter__(self) -> list[str]:
        global _READS, _HOOKED
        if not _HOOKED:
            sys.addaudithook(_audit)   # (audit hooks cannot be removed: it stays idle)
            _HOOKED = True
        self._outer, _READS = _READS, []
        return _READS

    def __exit__(self, *exc) -> None:
        global _READS
        inner, _READS = _READS, self._outer
        if _READS is not None:
            _READS.extend(inner)


def _foreign_roots() -> tuple[Path, ...]:
    """Folders whose files are not the model's own: the interpreter, installed packages
    (their versions are part of a cache key) and modeler itself (hashed as a whole)."""
    roots = {sys.prefix, sys.base_prefix, sys.exec_prefix,
             *(sysconfig.get_paths().get(k) for k in ("stdlib", "purelib", "platlib")),
             str(Path(__file__).resolve().parent)}
    return tuple(Path(r).resolve() for r in roots if r)


def _is_own(path: Path, roots: tuple[Path, ...]) -> bool:
    return path.is_file() and (path.is_relative_to(resources.models_dir().resolve())
                               or not any(path.is_relative_to(r) for r in roots))


def _referenced_modules(module: ModuleType, roots, seen: set[str]) -> None:
    """Names of the model's own modules that ``module`` uses (imported before this load
    too), followed through their own globals."""
    for value in list(vars(module).values()):
        used = value if isinstance(value, ModuleType) else sys.modules.get(
            getattr(value, "__module__", None) or "")
        f = getattr(used, "__file__", None)
        if used is None or not f or used.__name__ in seen:
            continue
        if _is_own(Path(f).resolve(), roots):
            seen.add(used.__name__)
            _referenced_modules(used, roots, seen)


def _own_files(paths, modules_before: set[str], module: ModuleType | None = None
               ) -> tuple[Path, ...]:
    """The model's own files: of ``paths`` read, of the modules imported since
    ``modules_before`` and of those ``module`` uses, the source and data files outside
    :func:`_foreign_roots` (the shipped models' files count as own)."""
    roots = _foreign_roots()
    names = set(sys.modules) - modules_before
    if module is not None:
        _referenced_modules(module, roots, names)
    found = {f for n in names if (f := getattr(sys.modules.get(n), "__file__", None))}
    found.update(p for p in paths if not p.endswith(".pyc"))
    return tuple(sorted({Path(f).resolve() for f in found if _is_own(Path(f).resolve(), roots)}))


#: What ``simulation_defaults`` may return: key -> (accepted types, what is expected).
_DEFAULTS = {"t_end": ((numbers.Real,), "a time [s]"),
             "static_start": ((bool,), "true or false"),
             "jacobian": ((str,), "'full', 'simplified' or 'modal'"),
             "parameters": ((dict,), "a dict of parameter name -> number"),
             "runtime": ((dict,), "a dict of RuntimeOptions fields"),
             "log": ((str, list, tuple), "channel groups, 'bodies,accelerations' or a list "
                     "of names (docs/results.md)")}


def _defaults_problem(out) -> str | None:
    """What is wrong with a ``simulation_defaults`` result (None: nothing); the values
    themselves (times, parameters, runtime fields) are checked where they are used."""
    if not isinstance(out, dict):
        return f"{type(out).__name__}, expected a dict with some of {', '.join(_DEFAULTS)}"
    for key, value in out.items():
        if key not in _DEFAULTS:
            return f"the unknown key {key!r}; expected some of {', '.join(_DEFAULTS)}"
        kinds, expected = _DEFAULTS[key]
        if not isinstance(value, kinds) or (bool not in kinds and isinstance(value, bool)):
            return f"{key} = {value!r}, expected {expected}"
    if out.get("jacobian", "full") not in ("full", "simplified", "modal"):
        return f"jacobian = {out['jacobian']!r}, expected {_DEFAULTS['jacobian'][1]}"
    bad = [k for k, v in out.get("parameters", {}).items()
           if not isinstance(k, str) or isinstance(v, bool) or not isinstance(v, numbers.Real)]
    if bad:
        return f"parameters {bad[0]!r} = {out['parameters'][bad[0]]!r}, expected a number"
    return None


@dataclass
class ModelFile:
    """An imported model file, before its ``model`` function runs.

    path:   the model file (resolved).
    module: the imported module (hooks: simulation_defaults, summarize, plot).
    kwargs: the model arguments, converted to the function's types.
    reads:  the model's own files read so far (the file, local modules, data).
    """

    path: Path
    module: ModuleType
    kwargs: dict
    reads: tuple[Path, ...] = field(default=())

    @property
    def name(self) -> str:
        """The model's reference name: the file's stem, or its folder for NAME/model.py."""
        return self.path.parent.name if self.path.name == "model.py" else self.path.stem

    def defaults(self) -> dict:
        """The file's ``simulation_defaults(args)`` (t_end, static_start, jacobian,
        parameters, runtime), or {} without that hook."""
        fn = getattr(self.module, "simulation_defaults", None)
        if not callable(fn):
            return {}
        try:
            out = fn(self.kwargs)
        except (Exception, SystemExit) as exc:
            raise user_code_error(exc, self.path, "simulation_defaults") from exc
        problem = _defaults_problem(out)
        if problem:
            raise ModelLoadError(f"{_shown(self.path)}: simulation_defaults() returned "
                                 f"{problem}; fix the model file", self.path, None,
                                 "simulation_defaults")
        return dict(out)

    def model(self) -> Model:
        """Call the file's ``model(**kwargs)``; the Model keeps this file as ``source``."""
        before = set(sys.modules)
        with _reads() as reads:
            try:
                model = self.module.model(**self.kwargs)
            except (Exception, SystemExit) as exc:   # the user's code: any is a bad input
                raise user_code_error(exc, self.path, "model") from exc
        if not isinstance(model, Model):
            raise ModelLoadError(f"{_shown(self.path)}: model() returned "
                                 f"{type(model).__name__}, expected a Model", self.path,
                                 None, "model")
        self.reads = tuple(sorted(set(self.reads)
                                  | set(_own_files(reads, before, self.module))))
        _USER_FILES.update(str(p) for p in self.reads if p.suffix == ".py")
        # optional hooks of the model file, used by the CLI: simulation_defaults(args) -> dict,
        # summarize(result, args) -> dict, plot(result, args, out_dir) -> list of paths
        model.source_module = self.module
        model.source_args = dict(self.kwargs)
        model.source = self
        return model


def load_model_file(ref: str, model_args: dict[str, str] | None = None) -> ModelFile:
    """Import the model file ``ref`` and convert ``model_args`` (strings) to the types of
    its ``model`` function's defaults or annotations; the function is not called yet."""
    path = find_model_file(ref)
    digest = hashlib.sha1(str(path).encode()).hexdigest()[:10]
    spec = importlib.util.spec_from_file_location(f"modeler_model_{path.stem}_{digest}", path)
    module = importlib.util.module_from_spec(spec)
    before = set(sys.modules)
    _USER_FILES.add(os.path.realpath(path))
    with _reads() as reads:
        try:
            spec.loader.exec_module(module)
        except (Exception, SystemExit) as exc:
            err = user_code_error(exc, path, None)
            raise ModelLoadError(f"could not import the model file: {err}", err.path,
                                 err.line, err.function) from exc
    fn = getattr(module, "model", None)
    if not callable(fn):
        raise ModelLoadError(f"{_shown(path)}: expected a function model(...) returning a "
                             "Model", path)
    sig = inspect.signature(fn)
    kwargs = {}
    for key, raw in (model_args or {}).items():
        if key not in sig.parameters:
            raise ModelLoadError(f"--model-arg {key}: {path.stem} takes "
                                 f"{', '.join(sig.parameters) or 'no arguments'}")
        prm = sig.parameters[key]
        try:
            kwargs[key] = _coerce(raw, prm.default, prm.annotation)
        except ValueError as exc:
            raise ModelLoadError(f"--model-arg {key}={raw}: {exc}") from None
    reads = tuple(sorted({path, *_own_files(reads, before, module)}))
    _USER_FILES.update(str(p) for p in reads if p.suffix == ".py")
    return ModelFile(path, module, kwargs, reads)


def load_model(ref: str, model_args: dict[str, str] | None = None) -> Model:
    """Import the model file ``ref`` and call its ``model`` function with ``model_args``
    (strings converted to the types of the function's defaults or annotations)."""
    return load_model_file(ref, model_args).model()
