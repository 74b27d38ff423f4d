"""The artifact cache: keyed before derivation, a hit derives and renders nothing and builds
no model; a changed model file, local module or data file misses; a damaged library,
source or runtime object is rebuilt; the shared runtime compiles once; the model's
defaults apply through the Python API as through the CLI."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from modeler import pipeline
from modeler.cli import main
from modeler.loader import ModelFile, load_model_file
from modeler.pipeline import build, plan_run, run, simulate
from modeler.runtime import RuntimeOptions

pytestmark = pytest.mark.xdist_group("artifacts")

#: A pendulum whose length comes from a local data file and whose mass from a local module.
MODEL = '''
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import helper  # noqa: E402

from modeler.model import Model


def simulation_defaults(args):
    return {"t_end": 0.05, "parameters": {"link.mass": helper.MASS * 2},
            "runtime": {"velocity_iterations": 4}}


def model(scale: float = 1.0):
    length = json.loads((HERE / "data.json").read_text())["length"] * scale
    m = Model("filependulum", gravity=(0.0, 0.0, -9.81))
    link = m.rigid_body("link", mass=helper.MASS, inertia=(0.01, 0.01, 0.01),
                        position=(length / 2, 0, 0))
    m.revolute("hinge", m.ground.marker("pivot"), link.marker("pivot", (-length / 2, 0, 0)),
               axis=(0, 1, 0))
    return m
'''


@pytest.fixture
def model_dir(tmp_path, monkeypatch) -> Path:
    # each test's folder has its own helper.py: the bare "import helper" must find it
    monkeypatch.delitem(sys.modules, "helper", raising=False)
    folder = tmp_path / "filependulum"
    folder.mkdir()
    (folder / "model.py").write_text(MODEL)
    (folder / "helper.py").write_text("MASS = 1.0\n")
    (folder / "data.json").write_text(json.dumps({"length": 1.0}))
    return folder


def _forbid_derivation(monkeypatch):
    def boom(*_a, **_k):
        raise AssertionError("derived, rendered or built the model on a cache hit")
    monkeypatch.setattr(pipeline, "_derive_and_build", boom)
    monkeypatch.setattr(ModelFile, "model", boom)


@pytest.mark.parametrize("backend", ["numpy", "c"])
def test_a_hit_derives_nothing_and_runs_the_same(model_dir, tmp_path, monkeypatch, backend):
    cache = tmp_path / "cache"
    first = build(load_model_file(str(model_dir)), backend, cache=cache)
    assert not first.artifact_hit and first.entry is not None
    reads = json.loads(Path(first.entry).read_text())["reads"]
    assert {Path(p).name for p in reads} >= {"model.py", "helper.py", "data.json"}
    ref = simulate(first, options=RuntimeOptions(t_end=0.05))
    _forbid_derivation(monkeypatch)
    second = build(load_model_file(str(model_dir)), backend, cache=cache)
    assert second.artifact_hit and second.meta == first.meta
    assert second.signatures == first.signatures
    again = simulate(second, options=RuntimeOptions(t_end=0.05))
    np.testing.assert_array_equal(again.x, ref.x)   # the same library or module: same bits


@pytest.mark.parametrize("change", ["model.py", "helper.py", "data.json", "args"])
def test_any_input_of_the_model_changes_the_key(model_dir, tmp_path, change):
    cache = tmp_path / "cache"
    first = build(load_model_file(str(model_dir)), "numpy", cache=cache)
    assert first.meta.x0[0] == pytest.approx(0.5)      # CoG at half the 1 m length
    args = {}
    if change == "args":
        args = {"scale": "1.5"}
    elif change == "data.json":
        (model_dir / change).write_text(json.dumps({"length": 1.2}))
    else:
        path = model_dir / change
        path.write_text(path.read_text() + "\n# edited\n")
    built = build(load_model_file(str(model_dir), args), "numpy", cache=cache)
    assert not built.artifact_hit
    # the new kernels are those of the changed model: 1.2 m from data.json, 1.5 m by scale
    cog = {"data.json": 0.6, "args": 0.75}.get(change, 0.5)
    assert built.meta.x0[0] == pytest.approx(cog)


def test_a_damaged_library_or_source_is_rebuilt(model_dir, tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    first = build(load_model_file(str(model_dir)), "c", cache=cache)
    lib = first.library
    ref = simulate(first, options=RuntimeOptions(t_end=0.05))
    # truncated, as a new file: this process has the old one mapped (cutting it would crash us)
    cut = lib.with_name("cut.so")
    cut.write_bytes(lib.read_bytes()[: lib.stat().st_size // 3])
    os.replace(cut, lib)
    rebuilt = build(load_model_file(str(model_dir)), "c", cache=cache)
    assert not rebuilt.artifact_hit and rebuilt.compiled
    np.testing.assert_array_equal(simulate(rebuilt, options=RuntimeOptions(t_end=0.05)).x,
                                  ref.x)
    source = next(first.directory.glob("*_kernels.c"))
    source.write_text("")                                            # emptied source
    for entry in (cache / "artifacts").glob("*.json"):
        entry.unlink()
    fixed = build(load_model_file(str(model_dir)), "c", cache=cache)
    assert fixed.compiled and source.stat().st_size > 1000
    np.testing.assert_array_equal(simulate(fixed, options=RuntimeOptions(t_end=0.05)).x, ref.x)


def test_the_python_api_applies_the_model_defaults_like_the_cli(model_dir, tmp_path,
                                                                monkeypatch):
    monkeypatch.setenv("MODELER_CACHE", str(tmp_path / "cache"))
    plan = plan_run(load_model_file(str(model_dir)).defaults())
    assert plan.options.t_end == 0.05 and plan.options.velocity_iterations == 4
    assert plan.parameters == {"link.mass": 2.0}
    api = run(str(model_dir), backend="numpy")
    built = build(load_model_file(str(model_dir)), "numpy")
    plain = simulate(built)                                # the defaults as well
    out = tmp_path / "cli" / "r.csv"
    assert main(["simulate", str(model_dir), "--backend", "numpy", "--no-plot",
                 "--out", str(out)]) == 0
    cli = np.genfromtxt(out, delimiter=",", skip_header=1)
    assert api.t[-1] == pytest.approx(0.05) and len(cli) == len(api.t)
    np.testing.assert_array_equal(plain.x, api.x)
    np.testing.assert_allclose(cli[:, 1:4], api.x[:, :3], rtol=0, atol=0)
    # and the default mass (2 kg, not the 1 kg of the model) is what ran: the same as --set
    out2 = tmp_path / "cli" / "set.csv"
    assert main(["simulate", str(model_dir), "--backend", "numpy", "--no-plot",
                 "--set", "link.mass=2", "--out", str(out2)]) == 0
    np.testing.assert_array_equal(np.genfromtxt(out2, delimiter=",", skip_header=1), cli)


def test_cache_list_and_clean(model_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MODELER_CACHE", str(tmp_path / "cache"))
    build(load_model_file(str(model_dir)), "numpy")
    capsys.readouterr()
    assert main(["cache", "list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    kinds = sorted(i["kind"] for i in listed["items"])
    assert kinds == ["entry", "kernels"]
    assert all(i["model"] == "filependulum" and i["size"] > 0 for i in listed["items"])
    assert main(["cache", "clean", "--model", "other"]) == 0
    assert len(list((tmp_path / "cache").rglob("*.py"))) == 1        # nothing of ours gone
    assert main(["cache", "clean"]) == 0
    assert not list((tmp_path / "cache").rglob("*.py"))
    assert not list((tmp_path / "cache" / "artifacts").glob("*.json"))


def test_a_cached_cli_run_imports_no_derivation_and_no_plotting(model_dir, tmp_path):
    env = dict(os.environ, MODELER_CACHE=str(tmp_path / "cache"))
    argv = ["simulate", str(model_dir), "--no-plot", "--out", str(tmp_path / "r.csv")]
    probe = textwrap.dedent(f"""
        import sys
        from modeler.cli import main
        code = main({argv!r})
        heavy = sorted(m for m in ("sympy", "matplotlib", "jinja2", "modeler.symbolic",
                                   "modeler.codegen.ir", "modeler.codegen.backends")
                       if m in sys.modules)
        print("HEAVY", ",".join(heavy))
        sys.exit(code)
    """)
    cold = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True,
                          text=True, check=True)
    assert "modeler.symbolic" in cold.stdout            # the probe sees a derivation
    warm = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True,
                          text=True, check=True)
    assert "HEAVY \n" in warm.stdout, warm.stdout
    assert '"artifact_cached": true' in (tmp_path / "summary.json").read_text()


def test_the_shared_runtime_compiles_once_and_a_damaged_object_is_rebuilt(model_dir, tmp_path):
    from modeler.build import BuildConfig, runtime_objects
    from modeler.build.artifacts import entries

    cache, config = tmp_path / "cache", BuildConfig.from_environment()
    first = build(load_model_file(str(model_dir)), "c", cache=cache)
    ref = simulate(first, options=RuntimeOptions(t_end=0.05))
    folder = runtime_objects.start(cache, config)
    assert not folder.compiled                     # the build above left them in the cache
    objects = folder.objects()
    assert sorted(o.name for o in objects) == ["modeler_linalg.o", "modeler_runtime.o"]
    # a second model links the same objects: nothing of the runtime is compiled again
    stamp = {o: o.stat().st_mtime_ns for o in objects}
    other = build(load_model_file(str(model_dir), {"scale": "1.5"}), "c", cache=cache)
    assert other.compiled and {o: o.stat().st_mtime_ns for o in objects} == stamp
    # a truncated object fails its checksum: compiled again, and the library still works
    objects[0].write_bytes(objects[0].read_bytes()[:100])
    again = runtime_objects.start(cache, config)
    assert again.compiled and again.objects()[0].stat().st_size > 100
    for entry in (cache / "artifacts").glob("*.json"):
        entry.unlink()
    for lib in cache.glob("*/lib*.so"):
        lib.unlink()
    rebuilt = build(load_model_file(str(model_dir)), "c", cache=cache)
    np.testing.assert_array_equal(simulate(rebuilt, options=RuntimeOptions(t_end=0.05)).x,
                                  ref.x)
    assert {i["kind"] for i in entries(cache)} == {"entry", "kernels", "runtime"}
