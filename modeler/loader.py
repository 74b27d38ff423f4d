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
import os
from pathlib import Path

from . import resources
from .model import Model


class ModelLoadError(ValueError):
    pass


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


def load_model(ref: str, model_args: dict[str, str] | None = None) -> Model:
    """Import the model file ``ref`` and call its ``model`` function with ``model_args``
    (strings converted to the types of the function's defaults or annotations)."""
    path = find_model_file(ref)
    digest = hashlib.sha1(str(path).encode()).hexdigest()[:10]
    spec = importlib.util.spec_from_file_location(f"modeler_model_{path.stem}_{digest}", path)
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        raise ModelLoadError(f"{path}: could not import the model file: "
                             f"{type(exc).__name__}: {exc}") from exc
    fn = getattr(module, "model", None)
    if not callable(fn):
        raise ModelLoadError(f"{path}: expected a function model(...) returning a Model")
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
    try:
        model = fn(**kwargs)
    except (ValueError, TypeError) as exc:
        raise ModelLoadError(f"{path.stem}: {exc}") from exc
    if not isinstance(model, Model):
        raise ModelLoadError(f"{path}: model() returned {type(model).__name__}, expected Model")
    # optional hooks of the model file, used by the CLI: simulation_defaults(args) -> dict,
    # summarize(result, args) -> dict, plot(result, args, out_dir) -> list of paths
    model.source_module = module
    model.source_args = dict(kwargs)
    return model
