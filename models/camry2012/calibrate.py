"""Strut preloads for static equilibrium in the design pose.

Replaces each strut spring by a rod of its design length (``--model-arg calibrate=true``),
finds the static equilibrium and reads the rods' multipliers: the strut force that holds
the design pose under the given masses and the road height of model.road_height(). Prints
the preloads to copy into model.STRUT_PRELOAD, and the resulting tire loads and CoG height.

    .venv/bin/python models/camry2012/calibrate.py [--rigid]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from modeler.loader import load_model  # noqa: E402
from modeler.pipeline import build  # noqa: E402
from modeler.runtime import RuntimeOptions  # noqa: E402
from modeler.runtime.reference import ReferenceRuntime  # noqa: E402
from modeler.runtime.statics import static_equilibrium  # noqa: E402
from modeler.symbolic import parameter_vector  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rigid", action="store_true", help="rigid car body variant")
    args = ap.parse_args()
    model = load_model("camry2012", {"calibrate": "true", "maneuver": "straight",
                                     "flexible": "false" if args.rigid else "true"})
    built = build(model, "numpy")
    meta = built.meta
    rt = ReferenceRuntime(built.kernels, parameter_vector(meta), RuntimeOptions())
    x0, _ = rt.initial_state()
    x, lam, res = static_equilibrium(rt, 0.0, x0)
    rows = {c.name: c.rows for c in meta.constraints}
    print(f"static equilibrium residual {res:.2e}")
    for corner in ("fl", "fr", "rl", "rr"):
        a, _ = rows[f"strut_{corner}"]
        # rod g = (|d|^2 - l^2)/(2 l): the force on the dome is -lambda e, so lambda is the
        # rod tension [N], the spring-damper's preload convention (compression < 0)
        print(f"  strut_{corner}: preload (tension) {lam[a]:+.1f} N")
    zeros = np.zeros(meta.n_z)
    u, du = rt.inputs(0.0)
    y = built.kernels("outputs", 0.0, x, zeros, u, du, rt.p)[0]
    names = [o.name for o in meta.outputs]
    fz = sum(y[names.index(f"tire_Fz_{c}")] for c in ("fl", "fr", "rl", "rr"))
    weight = sum(b.mass for b in meta.bodies) * 9.81
    body = next(b for b in meta.bodies if b.name == "car_body")
    print(f"  tire loads sum {fz:.1f} N vs weight {weight:.1f} N; car body CoG z "
          f"{x[body.x[0] + 2]:.4f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
