"""``modeler generate MODEL``: write (or ``--check``) generated kernels."""
from __future__ import annotations

import sys
from pathlib import Path

from .. import codegen
from ..loader import REPO_ROOT
from ..symbolic import derive
from .common import add_model_arguments, load, model_defaults, reported_errors

BACKEND_CHOICES = ("numpy", "c")


def add_parser(sub) -> None:
    p = sub.add_parser("generate", help="generate kernels (or check them against golden files)",
                       description="Derive the model and write its generated kernels. With "
                       "--check, regenerate into memory and compare with the files in the "
                       "output folder instead (exit code 1 and a unified diff on a change).")
    add_model_arguments(p)
    p.add_argument("--backend", choices=BACKEND_CHOICES + ("all",), default="all",
                   help="which kernels to generate (default: all)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default generated/<model>/<backend>/)")
    p.add_argument("--jacobian", choices=("full", "simplified", "modal"), default=None,
                   help="step Jacobian variant (docs/method.md): full, simplified (no gyroscopic/"
                   "Coriolis terms) or modal (simplified, and element loads on flexible bodies "
                   "linearised through their reference frames only); default: the model's "
                   "(as simulate uses it), else full")
    p.add_argument("--check", action="store_true",
                   help="compare with the existing files instead of writing")
    p.set_defaults(run=run)


def default_dir(model_name: str, backend: str) -> Path:
    return REPO_ROOT / "generated" / model_name / backend


def run(args) -> int:
    with reported_errors():
        model = load(args)
        jacobian = args.jacobian or model_defaults(model).get("jacobian", "full")
        kernel_set = derive(model, jacobian).kernel_set
    backends = BACKEND_CHOICES if args.backend == "all" else (args.backend,)
    status = 0
    for backend in backends:
        out = args.out if args.out is not None and len(backends) == 1 else (
            (args.out / backend) if args.out is not None else default_dir(model.name, backend))
        if args.check:
            diff = codegen.check(kernel_set, backend, out)
            if diff:
                sys.stdout.write(diff)
                print(f"modeler: {model.name} ({backend}): generated code differs from {out}; "
                      "if the change is intended, run: make update-golden", file=sys.stderr)
                status = 1
            else:
                print(f"{model.name} ({backend}): {out} is up to date")
        else:
            for path in codegen.generate(kernel_set, backend, out):
                print(path)
    return status
