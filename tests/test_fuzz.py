"""Property-based fuzzing: random command lines and random model descriptions give either
success or a clear error (exit code 2 with one message, a ValueError naming the element),
never a traceback, an internal error or another exception.

Bounded for speed: every command line has a --t-end of at most 0.02 s and a --h of at
least 1 ms (at most 20 steps of the pendulum on the NumPy backend).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from modeler.cli import main
from modeler.model import Model

FUZZ = settings(max_examples=60, deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

#: (not "1_000": Python's float() reads it as 1000, a 1000 s run)
BAD_NUMBERS = ["0", "-1", "-0.0", "nan", "inf", "-inf", "abc", "", "1e", "0x10", "1,5"]


def mostly(good: st.SearchStrategy, bad: st.SearchStrategy) -> st.SearchStrategy:
    """``good`` four times in five, else ``bad``: most examples get past the first check."""
    return st.integers(0, 4).flatmap(lambda i: bad if i == 0 else good)


def numbers(good) -> st.SearchStrategy[str]:
    """Command-line number strings: ``good`` (a strategy of valid ones) or a bad one."""
    return mostly(good, st.sampled_from(BAD_NUMBERS))


def floats(lo: float, hi: float) -> st.SearchStrategy[str]:
    return st.floats(lo, hi, allow_nan=False).map(repr)


def ints(lo: int, hi: int) -> st.SearchStrategy[str]:
    return st.integers(lo, hi).map(str)


PARAMETERS = ["link.mass", "link.Iyy", "link.Ixy", "gravity.z", "link.colour", "hinge"]

FLAGS = {
    "--h": numbers(floats(1e-3, 1.0)),
    "--projection-iterations": numbers(ints(-2, 8)),
    "--velocity-iterations": numbers(ints(-2, 8)),
    "--refactor-every": numbers(ints(-1, 5)),
    "--log-every": numbers(ints(-1, 30)),
    "--projection-fail-tol": numbers(floats(1e-300, 1.0)),
    "--projection": st.sampled_from(["simplified", "newton", "fast", ""]),
    "--projection-weight": st.sampled_from(["mass", "identity", "none"]),
    "--velocity-constraint": st.sampled_from(["tangent", "linearised", "exact"]),
    "--jacobian": st.sampled_from(["full", "simplified", "modal", "exact"]),
    "--set": st.tuples(st.sampled_from(PARAMETERS), numbers(floats(-1e3, 1e3))).map(
        lambda kv: f"{kv[0]}={kv[1]}"),
    # few values: each new one is a new model to derive
    "--model-arg": st.tuples(st.sampled_from(["length", "mass", "colour"]),
                             numbers(st.sampled_from(["0.5", "2", "-1"]))).map(
        lambda kv: f"{kv[0]}={kv[1]}"),
}
SWITCHES = ["--static-start", "--no-static-start", "--bogus", "-x"]


@st.composite
def command_lines(draw) -> list[str]:
    """A ``simulate pendulum --backend numpy`` command line with a short --t-end, then
    random flags (some repeated, some switches, some unknown)."""
    argv = ["simulate", "pendulum", "--backend", "numpy", "--no-plot",
            "--t-end", draw(numbers(floats(1e-3, 0.02)))]
    for _ in range(draw(st.integers(0, 5))):
        if draw(st.integers(0, 5)) == 0:
            argv.append(draw(st.sampled_from(SWITCHES)))
        else:
            flag = draw(st.sampled_from(sorted(FLAGS)))
            argv += [flag, draw(FLAGS[flag])]
    return argv


@given(argv=command_lines())
@FUZZ
def test_random_command_lines_succeed_or_fail_clearly(argv, tmp_path, capsys):
    out = tmp_path / "r.csv"
    out.unlink(missing_ok=True)          # tmp_path is shared by the examples
    try:
        code = main(argv + ["--out", str(out)])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert "Traceback" not in err and "internal error" not in err, (argv, err)
    assert code in (0, 1, 2), (argv, code, err)
    if code == 2:         # argparse's usage error, or modeler's one line
        assert "error: " in err, (argv, err)
        assert not out.exists(), argv            # refused before the run
    elif code == 1:       # a run that failed: its message, and the results so far
        assert err.startswith("modeler: "), (argv, err)
    else:
        assert out.is_file(), argv


# ------------------------------------------------------------------ model descriptions
def values(good: st.SearchStrategy) -> st.SearchStrategy:
    """A parameter value: ``good``, or a bad number or an object that is no number."""
    return st.integers(0, 9).flatmap(lambda i: good if i else st.sampled_from(
        [0.0, -1.0, math.nan, math.inf, -math.inf, 1e308, "abc", None, [1.0, 2.0]]))


vectors = st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3)
inertias = mostly(st.lists(st.floats(0.5, 1.0), min_size=3, max_size=3),
                  st.one_of(st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6),
                            st.sampled_from([np.diag([0.01, 0.01, 1.0]), np.ones((3, 3)),
                                             [[1.0, 2.0]], "heavy"])))


@st.composite
def models(draw) -> Model:
    """A body on a random joint to the ground, with random element parameters, and maybe a
    spring-damper or a rod beside it."""
    m = Model("fuzz", gravity=draw(mostly(vectors, st.sampled_from([(0, 0), "down"]))))
    body = m.rigid_body("bob", draw(values(st.floats(1e-3, 1e3))), draw(inertias),
                        position=draw(values(vectors)))
    pivot = m.ground.marker("pivot", draw(vectors))
    tip = body.marker("pivot", draw(vectors))
    joint = draw(st.sampled_from(["revolute", "prismatic", "spherical", "fixed", "rod"]))
    axis = draw(values(vectors))
    if joint == "revolute":
        m.revolute("j", pivot, tip, axis=axis)
    elif joint == "prismatic":
        m.prismatic("j", pivot, tip, axis=axis)
    elif joint == "rod":
        m.connection_rod("j", pivot, tip, length=draw(values(st.floats(1e-3, 5.0))))
    else:
        getattr(m, joint)("j", pivot, tip)
    if draw(st.booleans()):
        m.spring_damper("s", m.ground.marker("top", (0.0, 0.0, 1.0)),
                        body.marker("top", draw(vectors)),
                        stiffness=draw(values(st.floats(0.0, 1e5))),
                        damping=draw(values(st.floats(0.0, 1e3))),
                        preload=draw(values(st.floats(-1e3, 1e3))))
    return m


@given(data=st.data())
@FUZZ
def test_random_models_validate_or_name_the_problem(data):
    try:
        model = data.draw(models())
        resolved = model.validate()
    except ValueError as exc:         # ModelError is one: element, field, what was expected
        assert str(exc).strip(), repr(exc)
        return
    assert [b.name for b in resolved.rigid_bodies] == ["bob"]
    assert all(np.isfinite(float(p.value)) for p in resolved.parameters.values()
               if hasattr(p, "value"))


@pytest.mark.parametrize("value", ["abc", None, math.nan, -1.0])
def test_a_bad_mass_names_the_body_and_the_field(value):
    m = Model("fuzz")
    m.rigid_body("bob", value, np.eye(3) * 0.1)
    with pytest.raises(ValueError, match=r"bob\.mass"):
        m.validate()
