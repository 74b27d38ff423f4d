"""Result channels (issue 22): reactions against analytic mechanics, accelerations against
the logged velocities, Cardan angles unwrapped over whole turns, the tire loads against
the weight, and the CLI's refusals of bad groups and formats."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from modeler.cli import main
from modeler.loader import load_model
from modeler.model import Model, box_inertia
from modeler.pipeline import build, simulate
from modeler.runtime import RuntimeOptions

G = 9.81


def vec(table, stem):
    return np.column_stack([table.column(f"{stem}{a}") for a in "xyz"])


def vec_suffix(table, stem, suffix):
    return np.column_stack([table.column(f"{stem}{a}{suffix}") for a in "xyz"])


# ------------------------------------------------------------------ reactions
def test_pendulum_hinge_reaction_is_m_g_plus_centripetal():
    """The hinge's force on the link is m (a_cog - g) with the analytic acceleration of a
    compound pendulum: alpha = (r x m g) / I_O about the pivot, a = alpha x r + w x (w x r)
    at the logged pose r and angular velocity w; at the bottom |F| = m (g + l w^2)."""
    built = build(load_model("pendulum"), "numpy")
    res = simulate(built, built.parameters(), RuntimeOptions(h=1e-3, t_end=1.2),
                   log="bodies,reactions")
    tab = res.table()
    m, l = 1.0, 0.5
    Iyy = next(p.default for p in built.meta.parameters if p.name == "link.Iyy")
    r, w = vec(tab, "link.r"), vec(tab, "link.w")
    gv = np.array([0.0, 0.0, -G])
    alpha = np.cross(r, m * gv) / (Iyy + m * l * l)
    a = np.cross(alpha, r) + np.cross(w, np.cross(w, r))
    F = vec(tab, "hinge.link.F")
    np.testing.assert_allclose(F, m * (a - gv), rtol=0, atol=1e-9 * m * G)
    # the bottom of the swing (the CoG below the pivot): radial only, m (g + l w^2)
    k = int(np.argmin(r[:, 2]))
    assert 0.3 < tab.t[k] < 1.0 and abs(r[k, 0]) < 0.01
    np.testing.assert_allclose(np.linalg.norm(F[k]), m * (G + l * w[k, 1] ** 2), rtol=2e-3)
    # the same force in the link's axes, and the torque: the hinge holds the link's
    # rotation about its x and z axes only (about y it turns freely)
    assert tab.units["hinge.link.Fx"] == "N" and tab.frames["hinge.link.Fx"] == "world"
    assert tab.frames["hinge.link.Fx_B"] == "link"
    np.testing.assert_allclose(np.linalg.norm(vec_suffix(tab, "hinge.link.F", "_B"), axis=1),
                               np.linalg.norm(F, axis=1), rtol=1e-12)
    # torque about the CoG: the hinge force acts at the pivot, -r from the CoG
    T = vec(tab, "hinge.link.T")
    np.testing.assert_allclose(T[:, 1], np.cross(-r, F)[:, 1], atol=1e-9)


# ------------------------------------------------------------------ accelerations
def _double_pendulum(h):
    built = build(load_model("double_pendulum"), "numpy")
    return simulate(built, built.parameters(), RuntimeOptions(h=h, t_end=0.6),
                    log="bodies,accelerations").table()


def test_accelerations_match_velocity_differences_to_first_order_in_h():
    """The accelerations of the constrained dynamics at each logged state against the
    backward differences of the logged velocities: the difference shrinks with h (first
    order: halving h halves it)."""
    errors = []
    for h in (2e-3, 1e-3, 5e-4):
        tab = _double_pendulum(h)
        worst = 0.0
        for body in ("upper", "lower"):
            v, a = vec(tab, f"{body}.v"), vec(tab, f"{body}.a")
            w, al = vec_suffix(tab, f"{body}.w", "_B"), vec_suffix(tab, f"{body}.alpha", "_B")
            fd_lin, fd_ang = np.diff(v, axis=0) / h, np.diff(w, axis=0) / h
            scale = np.abs(a).max() + np.abs(al).max()
            worst = max(worst, np.abs(fd_lin - a[1:]).max() / scale,
                        np.abs(fd_ang - al[1:]).max() / scale)
            # world and body axes are the same vector
            np.testing.assert_allclose(np.linalg.norm(a, axis=1),
                                       np.linalg.norm(vec_suffix(tab, f"{body}.a", "_B"),
                                                      axis=1), rtol=1e-10, atol=1e-12)
        errors.append(worst)
    print("relative max |a - dv/h| at h = 2, 1, 0.5 ms:", errors)
    assert errors[0] < 0.05
    for coarse, fine in zip(errors, errors[1:]):
        assert 1.6 < coarse / fine < 2.5, errors


# ------------------------------------------------------------------ angles
def _spinners() -> Model:
    """Three free bodies without gravity, each spinning about one principal axis: x, z,
    and y (the last passes pitch = +-90 degrees, the gimbal lock of z-y-x, twice a turn)."""
    m = Model("spinners", gravity=(0.0, 0.0, 0.0))
    for name, axis in (("roller", 0), ("yawer", 2), ("pitcher", 1)):
        spin = np.zeros(3)
        spin[axis] = 3.0
        m.rigid_body(name, mass=1.0, inertia=box_inertia(1.0, (0.3, 0.5, 0.7)),
                     position=(float(axis), 0.0, 0.0), angular_velocity=spin)
    return m


def test_cardan_angles_unwrap_over_several_turns():
    """omega = 3 rad/s for 5 s: 2.4 turns, the angle 3 t without jumps at +-pi; spin
    about y keeps turning in pitch through the gimbal lock (roll and yaw stay 0 or turn
    by pi there: the other Cardan solution, continuous)."""
    built = build(_spinners(), "numpy")
    tab = simulate(built, built.parameters(), RuntimeOptions(h=1e-3, t_end=5.0),
                   log="bodies").table()
    # (the integrator turns by 2 atan(h w / 2) a step: 1.1e-5 rad short after 5 s)
    t = tab.t
    np.testing.assert_allclose(tab.column("roller.roll"), 3 * t, atol=2e-5)
    np.testing.assert_allclose(tab.column("yawer.yaw"), 3 * t, atol=2e-5)
    np.testing.assert_allclose(tab.column("pitcher.pitch"), 3 * t, atol=2e-5)
    for name in ("roller.pitch", "roller.yaw", "yawer.roll", "yawer.pitch"):
        np.testing.assert_allclose(tab.column(name), 0.0, atol=1e-9)
    for name in ("pitcher.roll", "pitcher.yaw"):
        steps = np.abs(np.diff(tab.column(name)))
        assert steps.max() < 1e-6, name           # no flip: continuous through the lock
    assert tab.units["yawer.yaw"] == "rad"


# ------------------------------------------------------------------ Camry
CAMRY = Path(__file__).resolve().parent.parent / "models" / "camry2012"


def camry_built():
    return build(load_model("camry2012", {"flexible": "true"}), "c", "modal")


def camry_run(maneuver_id, t_end, log, **options):
    sys.path.insert(0, str(CAMRY))
    import model as camry

    b = camry_built()
    params = b.parameters({"maneuver_id": maneuver_id})
    runtime = {**camry.simulation_defaults({})["runtime"], **options}
    return b, simulate(b, params, RuntimeOptions(h=1e-3, t_end=t_end, static_start=True,
                                                 **runtime), log=log)


@pytest.mark.xdist_group("camry")
def test_camry_tire_loads_carry_the_weight_at_the_static_start():
    """At the static start the four tires' vertical loads sum to the car's weight
    (sum of the body masses times g), and so do the vertical forces they apply."""
    b, res = camry_run(1.0, 0.05, "tires")
    tab = res.table()
    weight = sum(body.mass for body in b.meta.bodies) * G
    loads = sum(tab.column(f"tire_{c}.Fz") for c in ("fl", "fr", "rl", "rr"))
    lift = sum(tab.column(f"tire_{c}.Fz_W") for c in ("fl", "fr", "rl", "rr"))
    print("weight", weight, "sum Fz", loads[0], "sum Fz_W", lift[0])
    assert abs(loads[0] - weight) < 1e-3 * weight
    assert abs(lift[0] - weight) < 1e-3 * weight
    assert tab.units["tire_fl.Fz"] == "N" and tab.units["tire_fl.sy"] == "1"


@pytest.mark.xdist_group("camry")
def test_camry_circle_yaw_and_roll_unwrapped_over_a_full_turn():
    """The steady-state circle: the car body's yaw goes past a full turn without a jump,
    equal to the model's wrapped heading output modulo 2 pi; its roll stays continuous and
    equals the model's roll output."""
    _, res = camry_run(3.0, 40.0, "bodies", log_every=10)
    tab = res.table()
    yaw, roll = tab.column("car_body.yaw"), tab.column("car_body.roll")
    assert yaw[-1] - yaw[0] > 2 * np.pi                     # a full left turn
    assert np.abs(np.diff(yaw)).max() < 0.05 and np.abs(np.diff(roll)).max() < 0.01
    wrapped = np.angle(np.exp(1j * (yaw - tab.column("yaw"))))
    np.testing.assert_allclose(wrapped, 0.0, atol=1e-9)
    np.testing.assert_allclose(roll, tab.column("roll"), atol=2e-4)


# ------------------------------------------------------------------ CLI refusals
def exit_code(argv) -> int:
    """The exit code of ``modeler ARGV``: main returns 0, a failure raises SystemExit."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.mark.parametrize("argv,expected", [
    (["--out", "r.xlsx"], "--out r.xlsx: unknown results format '.xlsx'; expected a file "
                          "ending in .csv or .parquet"),
    (["--out", "results"], "unknown results format '(no suffix)'"),
    (["--log", "bodies,forces"], "--log: unknown channel group(s) 'forces'; expected some "
                                 "of bodies, accelerations, reactions, elements, elastic, "
                                 "tires"),
])
def test_bad_out_suffix_and_log_group_are_refused_before_any_work(tmp_path, capsys,
                                                                  monkeypatch, argv, expected):
    monkeypatch.chdir(tmp_path)
    assert exit_code(["simulate", "pendulum", "--backend", "numpy", *argv]) == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []                   # nothing built or written


def test_model_default_log_groups_and_a_bad_one(tmp_path, capsys):
    src = Path(__file__).resolve().parent.parent / "models" / "pendulum.py"
    good = tmp_path / "swing.py"
    good.write_text(src.read_text() + "\n\ndef simulation_defaults(args):\n"
                    "    return {'t_end': 0.1, 'log': 'bodies'}\n")
    out = tmp_path / "r.csv"
    assert main(["simulate", str(good), "--backend", "numpy", "--no-plot",
                 "--out", str(out)]) == 0
    header = out.read_text().splitlines()[0].split(",")
    assert "link.yaw" in header and "hinge.link.Fx" not in header
    assert main(["simulate", str(good), "--backend", "numpy", "--no-plot", "--log", "",
                 "--out", str(out)]) == 0                   # --log "" overrides: none
    assert "link.yaw" not in out.read_text().splitlines()[0]
    bad = tmp_path / "bad.py"
    bad.write_text(src.read_text() + "\n\ndef simulation_defaults(args):\n"
                   "    return {'log': ['bodies', 'wheels']}\n")
    capsys.readouterr()
    assert exit_code(["simulate", str(bad), "--backend", "numpy", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "simulation_defaults log: unknown channel group(s) 'wheels'" in err
    assert "Traceback" not in err
