"""``modeler audit MODEL``: Jacobian accuracy audit with a Markdown report, PNG heatmaps and
JSON. Exit code 0 if every check passes, 1 if any element exceeds its tolerance, 2 on a
usage or model error."""
from __future__ import annotations

import sys
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser(
        "audit", help="check every element's analytic Jacobians (AD, finite differences, "
        "SymPy) and the cost of the simplified Jacobian",
        description="Compare each element's structured (chain-rule) Jacobian blocks with full "
        "AD, central finite differences (with a step-size sweep) and, for elementary "
        "elements, an independent SymPy derivation, at the initial state, states along the "
        "model's manoeuvre and seeded random perturbations; and measure what the simplified "
        "Jacobian drops. Writes report.md, PNG heatmaps and audit.json to --out. Exit code 1 "
        "if any check exceeds its tolerance.")
    from .common import add_model_arguments, add_set_argument
    add_model_arguments(p)
    add_set_argument(p)
    p.add_argument("--out", type=Path, default=None,
                   help="report directory (default results/<model>/audit)")
    p.add_argument("--json", type=Path, default=None,
                   help="JSON file (default <out>/audit.json)")
    p.add_argument("--t-end", type=float, default=1.0,
                   help="length of the reference run whose states are sampled [s] (default 1)")
    p.add_argument("--h", type=float, default=1e-3, help="step of the reference run [s]")
    p.add_argument("--trajectory-states", type=int, default=3,
                   help="states sampled along the run (default 3)")
    p.add_argument("--random-states", type=int, default=3,
                   help="seeded random perturbations (default 3)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-simplified", action="store_true",
                   help="skip the simplified-Jacobian section")
    p.add_argument("--variant", choices=("simplified", "modal"), default="simplified",
                   help="the approximate Jacobian that section measures against the full one "
                   "(default simplified; modal: element loads on flexible bodies through "
                   "their reference frames only)")
    p.set_defaults(run=run)


def run(args) -> int:
    from .common import (UserError, load, output_dir, output_file, parse_sets,
                              reported_errors)
    from ..runtime import SimulationError
    from ..audit.checker import AuditOptions, audit
    from ..audit.report import write_report

    with reported_errors():
        if args.out is not None:       # checked before the audit, which takes a while
            output_dir(args.out, "--out")
        if args.json is not None:
            output_file(args.json, "--json")
        model = load(args)
        overrides = parse_sets(args.set)
        if not (0 < args.t_end < float("inf") and 0 < args.h <= args.t_end):
            raise UserError(f"--t-end {args.t_end:g} and --h {args.h:g}: expected finite "
                            "positive times [s] with h <= t_end")
        out = output_dir(args.out or Path("results") / model.name / "audit", "--out")
        options = AuditOptions(t_end=args.t_end, h=args.h,
                               n_trajectory=max(0, args.trajectory_states),
                               n_random=max(0, args.random_states), seed=args.seed,
                               simplified=not args.no_simplified, variant=args.variant)
        model_args = dict(pair.split("=", 1) for pair in args.model_arg)
        try:
            result = audit(model, options, params=overrides, model_args=model_args)
        except SimulationError as exc:
            raise UserError(f"no consistent initial state to audit at: {exc}") from None
    written = write_report(result, out, args.json)
    print(result.summary())
    worst = {}
    for c in result.checks:
        if not c.informational and c.reference in ("ad", "fd", "sympy"):
            worst[c.reference] = max(worst.get(c.reference, 0.0), c.error)
    print("  worst errors: " + ", ".join(f"{k} {v:.2e}" for k, v in sorted(worst.items())))
    print(f"  wrote {written['report']}")
    print(f"  wrote {written['json']}")
    print(f"  wrote {len(written['heatmaps'])} heatmaps in {Path(written['directory']) / 'heatmaps'}")
    if not result.passed:
        print(f"modeler audit: {len(result.failures)} check(s) above tolerance", file=sys.stderr)
        return 1
    return 0
