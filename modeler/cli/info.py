"""``modeler info MODEL``: bodies, coordinates, constraints and degrees of freedom."""
from __future__ import annotations

import json

from .common import add_model_arguments, load, reported_errors


def add_parser(sub) -> None:
    p = sub.add_parser("info", help="show bodies, coordinates, constraints and DOF",
                       description="Show a model's bodies, coordinates, constraint equations "
                       "per element and in total, and its degrees of freedom.")
    add_model_arguments(p)
    p.add_argument("--json", action="store_true", help="print JSON instead of tables")
    p.set_defaults(run=run)


def describe(model) -> dict:
    model = model.validate()  # the resolved elements: their markers are Marker objects
    bodies = [{"name": b.name, "kind": "flexible" if hasattr(b, "sid") else "rigid",
               "mass": b.mass_kg, "cog": [float(v) for v in b.cog_world],
               "n_elastic": int(getattr(b, "nq", 0))} for b in model.rigid_bodies]
    n_x = sum(b.n_x for b in model.rigid_bodies)
    n_z = sum(b.n_z for b in model.rigid_bodies)
    cons = [{"name": c.name, "kind": c.kind, "equations": c.n_equations,
             "bodies": [m.body.name for m in c.markers]} for c in model.constraints]
    n_g = sum(c["equations"] for c in cons)
    return {
        "model": model.name, "bodies": bodies, "n_bodies": len(bodies),
        "n_x": n_x, "n_z": n_z, "constraints": cons, "n_constraints": len(cons),
        "n_constraint_equations": n_g, "dof": n_z - n_g,
        "n_elastic": sum(b["n_elastic"] for b in bodies),
        "forces": [{"name": f.name, "kind": f.kind, "explicit": f.explicit} for f in model.forces],
        "parameters": len(model.parameters), "inputs": list(model.inputs),
        "outputs": list(model.outputs),
    }


def run(args) -> int:
    with reported_errors():
        d = describe(load(args))
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    print(f"model {d['model']}: {d['n_bodies']} bodies, n_x = {d['n_x']}, n_z = {d['n_z']}, "
          f"{d['n_constraint_equations']} constraint equations, {d['dof']} DOF")
    print("\nbodies")
    print(f"  {'name':<16} {'mass [kg]':>10}   cog [m]")
    for b in d["bodies"]:
        print(f"  {b['name']:<16} {b['mass']:>10.6g}   ({', '.join(f'{v:.3f}' for v in b['cog'])})")
    print("\nconstraints")
    print(f"  {'name':<20} {'kind':<16} {'equations':>9}   bodies")
    for c in d["constraints"]:
        print(f"  {c['name']:<20} {c['kind']:<16} {c['equations']:>9}   {' - '.join(c['bodies'])}")
    print(f"  {'total':<20} {'':<16} {d['n_constraint_equations']:>9}")
    if d["forces"]:
        print("\nforce elements")
        for f in d["forces"]:
            note = "   explicit in the step (simplified, modal Jacobians)" if f["explicit"] else ""
            print(f"  {f['name']:<20} {f['kind']:<16}{note}".rstrip())
    print(f"\ndegrees of freedom: n_z - equations = {d['n_z']} - "
          f"{d['n_constraint_equations']} = {d['dof']} (if the constraints are independent)")
    return 0
