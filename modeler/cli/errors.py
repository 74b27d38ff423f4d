"""How the command line reports a failure: one line style, documented exit codes.

Every command's exceptions end in :func:`report`, called by :func:`modeler.cli.main`:
``modeler: error: <what>, <where>, <what to do>`` on stderr and an exit code (docs/cli.md):

- 1: the run failed (a simulation stopped, the compiler failed, a file could not be written);
- 2: bad input (arguments, model files, parameters, environment variables, data files);
- 130 / 143: interrupted by SIGINT / SIGTERM;
- 141: stdout was closed early (``modeler ... | head``): nothing more is printed.

Anything else is a bug of modeler: "modeler: internal error: ..." and exit code 1. Only
``--debug`` prints a traceback.
"""
from __future__ import annotations

import os
import sys
import traceback

#: Exit codes (docs/cli.md).
RUN_FAILED, BAD_INPUT, BROKEN_PIPE, SIGINT_EXIT = 1, 2, 141, 130
#: What to do about an exception raised in the user's model file.
USER_CODE_HINT = "; fix the model file there (run with --debug for the traceback)"


def _loaded(*names: str) -> tuple[type, ...]:
    """The exception classes ``module:Class`` of modules already imported: an exception of
    a module never imported cannot have been raised, and a failure report imports nothing
    heavy (the runtime, SciPy) just to compare."""
    out = []
    for name in names:
        module, _, cls = name.partition(":")
        if module in sys.modules:
            out.append(getattr(sys.modules[module], cls))
    return tuple(out)


BAD_INPUT_TYPES = ("modeler.cli.common:UserError", "modeler.model.errors:ModelError",
                   "modeler.loader:ModelLoadError", "modeler.build.config:ConfigError",
                   "modeler.flex.sid:SIDError", "modeler.flex.fe_io:FEFileError",
                   "modeler.flex.cms:CMSError", "modeler.symbolic.laws:LawError",
                   "modeler.build.errors:CacheError")
RUN_FAILED_TYPES = ("modeler.runtime.errors:SimulationError",
                    "modeler.build.errors:CompileError", "modeler.codegen.errors:CodegenError",
                    "modeler.runtime.c.binding:AbiMismatchError")


def _interrupted(exc) -> tuple[int, str]:
    """Interrupted: where the run stopped and where its results are (when the exception
    carries ``results_path``; simulate writes them before it re-raises)."""
    where = "" if exc.t is None else f" at t = {exc.t:.6g} s (step {exc.step})"
    saved = getattr(exc, "results_path", None)
    tail = f"; results so far in {saved}" if saved else ""
    return exc.exit_code, f"modeler: interrupted by {exc.signal_name}{where}{tail}"


def _os_error(exc: OSError) -> str:
    what = exc.strerror or str(exc)
    if exc.filename is None:
        return f"modeler: error: {what}; check the disk and the paths given"
    return (f"modeler: error: {what}: {exc.filename}; check that the path exists, is "
            "of the right kind (file or folder) and is writable")


def classify(exc: BaseException) -> tuple[int, str | None]:
    """The exit code of ``exc`` and the line(s) to print (None: print nothing)."""
    if isinstance(exc, BrokenPipeError):
        return BROKEN_PIPE, None
    if isinstance(exc, _loaded("modeler.runtime.errors:Interrupted")):
        return _interrupted(exc)
    if isinstance(exc, KeyboardInterrupt):
        return SIGINT_EXIT, "modeler: interrupted by SIGINT"
    if isinstance(exc, _loaded(*RUN_FAILED_TYPES)):
        return RUN_FAILED, f"modeler: error: {exc}"
    loader = sys.modules.get("modeler.loader")
    user = loader.user_code_error(exc) if loader is not None else None
    if user is not None:    # raised in the user's model file (model(), a force law, ...)
        hint = USER_CODE_HINT if user.line is not None else ""
        return BAD_INPUT, f"modeler: error: {user}{hint}"
    if isinstance(exc, _loaded(*BAD_INPUT_TYPES)):
        return BAD_INPUT, f"modeler: error: {exc}"
    if isinstance(exc, OSError):
        return RUN_FAILED, _os_error(exc)
    if isinstance(exc, MemoryError):
        return RUN_FAILED, ("modeler: error: out of memory; shorten the run (--t-end) or "
                            "keep fewer steps (--log-every)")
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    text = lines[0][:300] if lines else ""      # one line: the traceback has the rest
    return RUN_FAILED, (f"modeler: internal error: {type(exc).__name__}"
                        f"{': ' + text if text else ''} (run with --debug for the traceback)")


def silence_stdout() -> None:
    """Point stdout at /dev/null, so the interpreter's flush at exit cannot fail again on a
    closed pipe (and print "Exception ignored ...")."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):   # not a real file (captured in a test)
        pass


def report(exc: BaseException, debug: bool = False) -> int:
    """Print ``exc`` in the CLI's style (with the traceback if ``debug``); its exit code."""
    code, message = classify(exc)
    if code == BROKEN_PIPE:
        silence_stdout()
    try:
        if debug:
            traceback.print_exception(type(exc), exc, exc.__traceback__, file=sys.stderr)
        if message:
            print(message, file=sys.stderr)
    except OSError:          # stderr closed too: the exit code is all that is left
        pass
    return code
