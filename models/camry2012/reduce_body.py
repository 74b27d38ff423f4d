"""Build the Camry car body FE model, write it, reduce it to SID and report.

    .venv/bin/python models/camry2012/reduce_body.py [--check]

Writes (deterministically: rerunning gives the same bytes)
    models/camry2012/data/fe/M.mtx, K.mtx   FE mass and stiffness (Matrix Market, symmetric)
    models/camry2012/data/fe/nodes.csv      node ids and coordinates (vehicle frame) [m]
    models/camry2012/data/car_body.sid.npz  SID, 12 boundary + 28 inner modes, 20 interface nodes

and prints mass, CoG, inertia, the first elastic frequencies with their mode type and the
Buckens residual.  ``--check`` writes nothing and compares a fresh reduction with the
committed SID file instead (exit code 1 on a difference).  The same SID is reproducible from
the FE files with ``modeler sid build`` (the command is printed; see README.md).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import body_fe  # noqa: E402  (this folder is not a package)
from modeler.flex.fe_io import read_fe_model, write_fe_model  # noqa: E402
from modeler.flex.report import elastic_frequencies_hz, sid_report  # noqa: E402
from modeler.flex.sid import ARRAY_FIELDS, SID  # noqa: E402
from modeler.flex.sid_io import load_sid, save_sid  # noqa: E402

FE_FILES = ("M.mtx", "K.mtx", "nodes.csv")
MAX_FE_BYTES = 2_000_000


def cli_command(out: str = "car_body.sid.npz") -> str:
    """The ``modeler sid build`` command that rebuilds the SID from the written FE files."""
    fe_dir = body_fe.FE_DIR.relative_to(HERE.parent.parent)
    ids = body_fe.interface_node_ids()
    return (f".venv/bin/modeler sid build --mass {fe_dir}/M.mtx --stiffness {fe_dir}/K.mtx "
            f"--nodes {fe_dir}/nodes.csv --free "
            f"--boundary {','.join(map(str, body_fe.boundary_node_ids()))} "
            f"--boundary-dofs translations --inner-modes {body_fe.N_INNER} "
            f"--interface {','.join(map(str, ids.values()))} --damping {body_fe.DAMPING} "
            f"--origin cog --name {body_fe.SID_NAME} --out {out}")


# Natural scale of each SID field for the comparison (fields that are zero in a mean-axis
# frame at the CoG are compared against the scale they would have otherwise).
def _scale(sid: SID, name: str, value: np.ndarray) -> float:
    j = float(np.max(np.abs(sid.J0)))
    natural = {"mc0": np.sqrt(sid.m * j), "mc1": np.sqrt(sid.m), "Ct0": np.sqrt(sid.m),
               "Cr0": np.sqrt(j), "frame_origin": 1.0}
    if name in natural:                               # [kg m], [kg^½], [kg^½ m], [m]
        return float(natural[name])
    return max(float(np.max(np.abs(value))) if value.size else 0.0, 1e-300)


def sid_difference(a: SID, b: SID) -> dict[str, float]:
    """Largest difference of every array field (and the interface nodes) relative to the
    field's scale; identical structure (names, node ids, nq) is required."""
    if a.nq != b.nq or [n.id for n in a.nodes] != [n.id for n in b.nodes]:
        return {"structure": float("inf")}
    out = {"m": abs(a.m - b.m) / a.m}
    for name in ARRAY_FIELDS:
        va, vb = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        out[name] = float(np.max(np.abs(va - vb))) / _scale(a, name, va) if va.size else 0.0
    for key in ("origin0", "phi", "psi"):
        va = np.array([getattr(n, key) for n in a.nodes])
        vb = np.array([getattr(n, key) for n in b.nodes])
        out[f"nodes.{key}"] = float(np.max(np.abs(va - vb)) / max(np.max(np.abs(va)), 1e-300))
    return out


def report(body: body_fe.BodyFE, sid: SID) -> str:
    m, cog, inertia = body_fe.mass_properties()
    rep = sid_report(sid)
    lines = [f"car body FE model: {body.fe.nodes.n_nodes} nodes, {body.n_elements} beam elements, "
             f"{body.fe.nodes.n_dofs} DOFs",
             f"  steel frame {body.structural_mass:.2f} kg + non-structural "
             f"{sum(body.nsm.values()):.2f} kg",
             f"  mass  {m:.12g} kg",
             f"  CoG   ({cog[0]:+.3e}, {cog[1]:+.3e}, {cog[2]:.12f}) m",
             "  inertia about the CoG [kg m^2]:"]
    lines += [f"    [{r[0]:10.3f} {r[1]:10.3f} {r[2]:10.3f}]" for r in inertia]
    lines.append("  first elastic free-free modes (FE):")
    for i, mode in enumerate(body_fe.classify_modes(10, body), start=1):
        lines.append(f"    {i:2d} {mode.freq_hz:7.2f} Hz  {mode.kind:28s} nodes {mode.nodes} "
                     f"sym {mode.symmetric:.2f} "
                     f"beam {mode.beam:.2f} twist/heave/sway {mode.twist:.2f}/{mode.heave:.2f}/"
                     f"{mode.sway:.2f}")
    f = elastic_frequencies_hz(sid)
    lines += [f"SID {sid.name!r}: {sid.nq} elastic coordinates "
              f"({len(body_fe.DOME_NAMES) * 3} boundary + {body_fe.N_INNER} inner), "
              f"{len(sid.nodes)} interface nodes, frame origin {np.round(sid.frame_origin, 12)}",
              f"  frequencies [Hz] {np.array2string(f[:10], precision=2)} ... {f[-1]:.1f}",
              f"  Buckens residual {rep['buckens_residual']:.2e}, CoG in K "
              f"{np.array2string(sid.cog, precision=2)}"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="compare a fresh reduction with the committed files, write nothing")
    args = parser.parse_args(argv)
    body = body_fe.build_body_fe()
    sid = body_fe.reduce_body(body)
    print(report(body, sid))

    if args.check:
        diff = sid_difference(load_sid(body_fe.SID_FILE), sid)
        worst = max(diff, key=diff.get)
        print(f"committed SID vs fresh reduction: largest relative difference {diff[worst]:.2e} "
              f"({worst})")
        return 0 if diff[worst] <= 1e-10 else 1

    body_fe.FE_DIR.mkdir(parents=True, exist_ok=True)
    paths = [body_fe.FE_DIR / name for name in FE_FILES]
    write_fe_model(body.fe, *paths)
    size = sum(p.stat().st_size for p in paths)
    print(f"wrote {', '.join(str(p.relative_to(HERE)) for p in paths)} ({size / 1e6:.2f} MB"
          f"{'' if size <= MAX_FE_BYTES else ' - too large to commit'})")
    save_sid(sid, body_fe.SID_FILE)
    print(f"wrote {body_fe.SID_FILE.relative_to(HERE)}")

    # the FE files reproduce the SID (the path `modeler sid build` takes)
    fe = read_fe_model(*paths)
    from_files = body_fe.reduce_body(body_fe.BodyFE(fe, body.structural_mass, body.nsm,
                                                     body.point_mass, body.member_lengths,
                                                     body.n_elements))
    diff = sid_difference(sid, from_files)
    print(f"SID from the written FE files: largest relative difference "
          f"{max(diff.values()):.2e}")
    with tempfile.TemporaryDirectory() as tmp:          # the file round-trips bit-exactly
        again = Path(tmp) / "again.npz"
        save_sid(load_sid(body_fe.SID_FILE), again)
        assert again.read_bytes() == body_fe.SID_FILE.read_bytes()
    print("reproduce with the CLI:\n  " + cli_command("car_body.sid.npz"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
