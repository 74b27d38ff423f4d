"""Plots a person can read: pages of at most six panels and readable size, distinct
colours, elastic coordinates labelled with their mode frequencies, paths at equal scale,
and no global matplotlib backend switch when the plotting modules are imported."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla
from matplotlib.colors import to_hex
from PIL import Image

from modeler import plots
from modeler.flex import SID, load_sid
from modeler.flex.report import coordinate_frequencies_hz

ROOT = Path(__file__).resolve().parents[1]
MAX_HEIGHT_PX = 1600


def test_importing_the_plot_modules_keeps_the_backend(tmp_path):
    """In a fresh interpreter with a non-Agg backend chosen (svg, as a notebook chooses its
    inline one), importing every plotting module and writing a figure leaves it."""
    code = textwrap.dedent(f"""
        import sys
        import matplotlib
        before = matplotlib.get_backend()
        sys.path.insert(0, {str(ROOT / "models" / "camry2012")!r})
        import modeler.plots, modeler.audit.report, report
        fig = modeler.plots.figure(2, 2)
        fig.subplots().plot([0, 1], [1, 0])
        modeler.plots.save(fig, sys.argv[1])
        print(before, matplotlib.get_backend(), "matplotlib.pyplot" in sys.modules)
    """)
    env = dict(os.environ, MPLBACKEND="svg")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "fig.png")],
                         capture_output=True, text=True, env=env, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["svg", "svg", "False"], out.stderr
    assert Image.open(tmp_path / "fig.png").size == (2 * plots.DPI, 2 * plots.DPI)


def test_pages_hold_at_most_six_panels_and_stay_readable(tmp_path):
    t = np.linspace(0.0, 1.0, 200)
    panels = [plots.Panel(f"p{k}", "y [m]", [("x", np.sin(t * k)), ("y", np.cos(t * k))])
              for k in range(7)]
    paths = plots.write_pages(t, panels, tmp_path / "r.png", "seven")
    assert [p.name for p in paths] == ["r.png", "r_2.png"]
    for path in paths:
        width, height = Image.open(path).size
        assert height <= MAX_HEIGHT_PX and width <= 1400, (path, width, height)
    with pytest.raises(ValueError):
        plots.grid(7)


@pytest.mark.parametrize("n", [2, 4, 10, 12, 20, 30])
def test_colours_are_distinct(n):
    assert len({to_hex(c) for c in plots.colours(n)}) == n


@pytest.mark.parametrize("suffix,expected", [
    ("rx", ("r", "x")), ("vz_B", ("v_B", "z")), ("q2", ("q", "q2")), ("yaw", ("angles", "yaw")),
    ("link.Fy_B", ("link.F_B", "y")), ("alphax", ("alpha", "x")), ("tension", ("tension", "")),
    ("length", ("length", "")), ("Tz_W", ("T_W", "z"))])
def test_channels_fall_into_vector_quantities(suffix, expected):
    assert plots.family(suffix) == expected


def _sid(Me, Ke) -> SID:
    nq = len(Me)
    z = np.zeros
    return SID(name="s", m=1.0, mc0=z(3), mc1=z((3, nq)), J0=np.eye(3), J1=z((3, 3, nq)),
               Ct0=z((nq, 3)), Cr0=z((nq, 3)), Cr1=z((nq, 3, nq)), Me=np.asarray(Me),
               Ke=np.asarray(Ke), De=z((nq, nq)), Gr=z((3, 3, nq)), Ge=z((nq, 3, nq)),
               Oe0=z((nq, 6)), Oe1=z((nq, 6, nq)), nodes=())


def test_mode_frequencies_of_the_coordinates_match_the_eigenproblem():
    sid = load_sid(ROOT / "models" / "free_flex.sid.npz")
    freq = coordinate_frequencies_hz(sid)
    # the generalised eigenproblem Ke v = w^2 Me v solved by LAPACK: the same frequencies
    omega = np.sqrt(sla.eigh(sid.Ke, sid.Me, eigvals_only=True))
    np.testing.assert_allclose(np.sort(freq), omega / (2 * np.pi), rtol=1e-12)
    assert plots.elastic_label(0, freq) == f"e1 ({plots.hz(freq[0])} Hz)"
    # a 2-mode SID by hand: k = 4 pi^2 m f^2 gives 1 Hz and 150 Hz
    two = _sid(np.diag([2.0, 0.5]), np.diag([2.0 * (2 * np.pi) ** 2, 0.5 * (300 * np.pi) ** 2]))
    np.testing.assert_allclose(coordinate_frequencies_hz(two), [1.0, 150.0], rtol=1e-14)
    assert [plots.elastic_label(k, coordinate_frequencies_hz(two)) for k in (0, 1)] == [
        "e1 (1 Hz)", "e2 (150 Hz)"]
    # coupled coordinates have no frequency each
    assert coordinate_frequencies_hz(_sid(np.eye(2), [[2.0, 0.5], [0.5, 1.0]])) is None


def test_elastic_panels_label_every_coordinate_with_its_frequency():
    freq = np.arange(1.0, 41.0) * 10.0
    panels = plots.elastic_panels(np.zeros((5, 40)), freq, "kg^0.5 m")
    assert len(panels) == 6 and max(len(p.lines) for p in panels) == 7
    labels = [name for p in panels for name, _ in p.lines]
    assert labels == [f"e{k + 1} ({plots.hz(freq[k])} Hz)" for k in range(40)]
    assert panels[0].title == "elastic coordinates e1-e7, 10-70 Hz"


def test_generic_plot_of_a_run(tmp_path):
    """The pendulum: a paths page at equal scale, bodies, elements (the hinge's
    reactions) and outputs, every page within size; the CoG path is a circle arc."""
    from modeler.pipeline import build, plan_run, simulate
    from modeler.loader import load_model_file
    from modeler.results import channel_set

    source = load_model_file("pendulum")
    built = build(source, "numpy")
    plan = plan_run(source.defaults(), h=1e-3, t_end=0.3)
    result = simulate(built, built.parameters(), plan.options)
    result.channel_set = channel_set(built, groups="bodies,reactions")
    paths = plots.plot_result(result, tmp_path / "results.png")
    assert [p.name for p in paths] == [
        "results_paths.png", "results_bodies.png", "results_bodies_2.png",
        "results_elements.png", "results_outputs.png"]
    for path in paths:
        assert Image.open(path).size[1] <= MAX_HEIGHT_PX
    groups = plots.group_panels(result, *plots.channels(result))
    titles = [p.title for p in groups["bodies"]]
    assert titles[:2] == ["link: position (world)", "link: velocity (world)"]
    assert all(len(p.lines) in (3, 4) for p in groups["bodies"])      # components
    assert [p.title for p in groups["elements"]][0] == "hinge: force on link (world)"
    assert [p.title for p in groups["outputs"]] == ["angle"]
    assert groups["outputs"][0].ylabel == "angle [rad]"
    # the paths panel is drawn at equal scale
    fig = plots.figure(4, 4)
    ax = fig.subplots()
    plots.body_paths(ax, result, plots.colours(1))
    assert ax.get_aspect() == 1.0 and ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "z [m]"


# ------------------------------------------------------------------ the Camry report
class _Drive:
    """A stand-in for a Camry result: the columns the report reads, of a car driving at
    15 m/s on a circle of 40 m (``turn``) or along x with a 3.5 m lane change."""

    backend = "c"

    def __init__(self, turn: bool):
        from types import SimpleNamespace

        self.t = t = np.linspace(0.0, 8.0, 801)
        v, radius = 15.0, 40.0
        if turn:
            yaw = v / radius * t
            x, y = radius * np.sin(yaw), radius * (1 - np.cos(yaw))
        else:
            x, y = v * t, 1.75 * (1 - np.cos(np.pi * np.clip(t - 2.0, 0, 4) / 2.0))
            yaw = np.gradient(y, x)
        cols = {"car_body.rx": x, "car_body.ry": y, "car_body.vx": np.gradient(x, t),
                "car_body.vy": np.gradient(y, t), "yaw": yaw,
                "yaw_rate": np.gradient(yaw, t), "roll": 0.01 * np.sin(t),
                "steering_wheel_angle": 0.5 * np.sin(t), "speed": np.full_like(t, v),
                "drive_torque": 100 * np.cos(t)}
        for c in ("fl", "fr", "rl", "rr"):
            for key in ("tire_Fx_{}", "tire_Fy_{}", "tire_Fz_{}", "strut_force_{}",
                        "road_wheel_angle_{}"):
                cols[key.format(c)] = np.sin(t + len(c))
        self.cols = cols
        self.x = np.outer(np.sin(t), np.linspace(1e-3, 2e-3, 40))
        self.meta = SimpleNamespace(x_names=tuple(f"car_body.q{k}" for k in range(40)))

    def column(self, name):
        return self.cols[name]


@pytest.fixture(scope="module")
def report():
    sys.path.insert(0, str(ROOT / "models" / "camry2012"))
    import report as camry_report
    return camry_report


def test_camry_circle_is_drawn_at_equal_scale_and_the_lane_change_stretched(report):
    ax = report.trajectory_figure(_Drive(turn=True), "circle").axes[0]
    assert ax.get_aspect() == 1.0 and "equal scale" in ax.get_title()
    # 120 m along, 3.5 m across: stretched across by a round factor (0.25 * 120 / 3.5 =
    # 8.6 rounds down to 5), named in the title
    ax = report.trajectory_figure(_Drive(turn=False), "dlc").axes[0]
    assert ax.get_aspect() == 5.0 and "y stretched x5" in ax.get_title()


def test_camry_pages_are_readable(report, tmp_path):
    paths = report.plot(_Drive(turn=True), "circle", tmp_path)
    assert [p.name for p in paths] == ["trajectory.png", "signals.png", "wheels.png",
                                       "circle.png", "elastic.png"]
    for path in paths:
        assert Image.open(path).size[1] <= MAX_HEIGHT_PX, path
