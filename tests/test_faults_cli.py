"""Catalogue of bad inputs and faults at the command line: each gets one clear message, the
documented exit code (docs/cli.md) and never a traceback.

Most cases run in-process through ``main([...])`` (fast); the ones about the process
itself (environment variables, a closed stdout, --debug) run ``python -m modeler``.
"""
from __future__ import annotations

import io
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest

from modeler.cli import main

ROOT = Path(__file__).resolve().parents[1]
SHIPPED_SID = ROOT / "models" / "free_flex.sid.npz"

PENDULUM = (ROOT / "models" / "pendulum.py").read_text()

#: model files by name: their text (a stand-alone file in the test's folder)
FILES = {
    "keyerr.py": """
        def model():
            table = {}
            return table["missing_key"]
        """,
    "zerodiv.py": """
        from modeler.model import Model

        def model():
            m = Model("z")
            ratio = 1 / 0
            return m
        """,
    "import_fails.py": """
        raise RuntimeError("no data for this car")

        def model():
            pass
        """,
    "syntax.py": "def model(:\n    pass\n",
    "no_module.py": """
        import no_such_module_for_modeler

        def model():
            pass
        """,
    "returns_none.py": "def model():\n    return None\n",
    "no_function.py": "MODEL = 1\n",
    "exits.py": "import sys\n\ndef model():\n    sys.exit(3)\n",
    "defaults_raise.py": PENDULUM + """
def simulation_defaults(args):
    raise RuntimeError("boom in defaults")
""",
    "defaults_list.py": PENDULUM + "\ndef simulation_defaults(args):\n    return [1, 2]\n",
    "defaults_runtime.py": PENDULUM + "\ndef simulation_defaults(args):\n"
                                      "    return {'runtime': 5}\n",
    "defaults_jacobian.py": PENDULUM + "\ndef simulation_defaults(args):\n"
                                       "    return {'jacobian': 'fast'}\n",
    "defaults_key.py": PENDULUM + "\ndef simulation_defaults(args):\n"
                                  "    return {'t_ned': 3.0}\n",
    "defaults_param.py": PENDULUM + "\ndef simulation_defaults(args):\n"
                                    "    return {'parameters': {'link.mass': 'heavy'}}\n",
    "bad_output.py": PENDULUM.replace("    return m\n", (
        "    m.output('bad', lambda s: s.nonexistent('link'))\n    return m\n")),
    "law_keyerr.py": """
        import numpy as np
        from modeler.model import Model

        def model():
            m = Model("law_keyerr")
            bob = m.rigid_body("bob", 1.0, np.eye(3) * 0.01, position=(0, 0, -1))
            m.spherical("j", m.ground.marker("o", (0, 0, 0)), bob.marker("o", (0, 0, 1)))
            m.force_law("f", (m.ground.marker("a", (0, 0, 0)), bob.marker("a", (0, 0, 0))),
                        lambda d, v, p: {}["k"])
            return m
        """,
    "huge_sid_model.py": """
        from pathlib import Path
        from modeler.model import Model

        def model():
            m = Model("flex")
            m.flexible_body("plate", Path(__file__).with_name("huge.npz"))
            return m
        """,
}


def write_files(folder: Path) -> None:
    for name, text in FILES.items():
        (folder / name).write_text(textwrap.dedent(text).lstrip("\n"))
    (folder / "a_file").write_text("not a folder\n")
    (folder / "a_folder").mkdir()
    write_bad_sids(folder)
    write_bad_matrices(folder)


# ------------------------------------------------------------------ SID and FE files
def _npy_header(shape, descr="<f8") -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False,
                                               "shape": shape})
    return buf.getvalue()


def _rewrite_sid(out: Path, change, compression=zipfile.ZIP_STORED) -> None:
    """The shipped SID file with ``change(name, bytes)`` applied to each member (None:
    dropped)."""
    with zipfile.ZipFile(SHIPPED_SID) as zin, zipfile.ZipFile(out, "w", compression) as zout:
        for info in zin.infolist():
            data = change(info.filename, zin.read(info))
            if data is not None:
                zout.writestr(info.filename, data)


def write_bad_sids(folder: Path) -> None:
    def huge(name, data):      # a header claiming 8 TB of float64
        return _npy_header((1_000_000, 1_000_000)) + data[128:] if name == "Me.npy" else data

    def pickled(name, data):
        return _npy_header((2,), "|O") + b"\x80\x04N." if name == "Ke.npy" else data

    _rewrite_sid(folder / "huge.npz", huge)
    _rewrite_sid(folder / "pickled.npz", pickled)
    _rewrite_sid(folder / "no_Ke.npz", lambda n, d: None if n == "Ke.npy" else d)
    _rewrite_sid(folder / "extra.npz", lambda n, d: d)
    with zipfile.ZipFile(folder / "extra.npz", "a") as zf:
        zf.writestr("readme.txt", "hello")
    _rewrite_sid(folder / "text_Me.npz", lambda n, d: (
        _npy_header((4, 4), "<U3") + b"\0" * 192 if n == "Me.npy" else d))
    _rewrite_sid(folder / "bomb.npz", huge, zipfile.ZIP_DEFLATED)
    (folder / "garbage.npz").write_text("not a zip archive")


def write_bad_matrices(folder: Path) -> None:
    (folder / "huge.mtx").write_text("%%MatrixMarket matrix array real general\n"
                                     "1000000 1000000\n1.0\n2.0\n")
    (folder / "complex.mtx").write_text("%%MatrixMarket matrix coordinate complex general\n"
                                        "2 2 1\n1 1 1.0 2.0\n")
    (folder / "nodes.csv").write_text("node,x,y,z\n1,0,0,0\n2,1,0,0\n")
    eye = "%%MatrixMarket matrix coordinate real symmetric\n12 12 12\n" + "".join(
        f"{i} {i} 1.0\n" for i in range(1, 13))
    (folder / "eye12.mtx").write_text(eye)
    (folder / "eye6.mtx").write_text(
        "%%MatrixMarket matrix coordinate real symmetric\n6 6 6\n"
        + "".join(f"{i} {i} 1.0\n" for i in range(1, 7)))


def sid_build(mass: str, stiffness: str = "eye12.mtx", out: str = "out.npz") -> list[str]:
    return ["sid", "build", "--mass", mass, "--stiffness", stiffness, "--nodes", "nodes.csv",
            "--free", "--boundary", "1", "--inner-modes", "1", "--out", out]


SIM = ["--backend", "numpy", "--t-end", "0.01", "--no-plot", "--out", "r/results.csv"]

#: (id, argv, environment, exit code, message parts); run in the folder of FILES
CASES = [
    # an exception in a model file names the file, the line and the function
    ("keyerror-in-model", ["info", "keyerr.py"], {}, 2,
     ["keyerr.py line 3 in model()", "KeyError: 'missing_key'", "fix the model file"]),
    ("zerodivision-in-model", ["info", "zerodiv.py"], {}, 2,
     ["zerodiv.py line 5 in model()", "ZeroDivisionError: division by zero"]),
    ("raise-at-import", ["info", "import_fails.py"], {}, 2,
     ["could not import the model file", "import_fails.py line 1",
      "RuntimeError: no data for this car"]),
    ("syntax-error", ["info", "syntax.py"], {}, 2, ["syntax.py line 1", "SyntaxError"]),
    ("missing-import", ["info", "no_module.py"], {}, 2,
     ["no_module.py line 1", "ModuleNotFoundError", "no_such_module_for_modeler"]),
    ("model-returns-none", ["info", "returns_none.py"], {}, 2,
     ["model() returned NoneType, expected a Model"]),
    ("no-model-function", ["info", "no_function.py"], {}, 2,
     ["expected a function model(...)"]),
    ("sys-exit-in-model", ["info", "exits.py"], {}, 2, ["exits.py line 4", "sys.exit(3)"]),
    ("defaults-raise", ["simulate", "defaults_raise.py", *SIM], {}, 2,
     ["in simulation_defaults()", "RuntimeError: boom in defaults"]),
    ("defaults-not-a-dict", ["simulate", "defaults_list.py", *SIM], {}, 2,
     ["simulation_defaults() returned list, expected a dict"]),
    ("defaults-runtime-not-a-dict", ["simulate", "defaults_runtime.py", *SIM], {}, 2,
     ["runtime = 5", "RuntimeOptions fields"]),
    ("defaults-bad-jacobian", ["generate", "defaults_jacobian.py", "--check"], {}, 2,
     ["jacobian = 'fast'", "'full', 'simplified' or 'modal'"]),
    ("defaults-unknown-key", ["simulate", "defaults_key.py", *SIM], {}, 2,
     ["unknown key 't_ned'"]),
    ("defaults-parameter-not-a-number", ["simulate", "defaults_param.py", *SIM], {}, 2,
     ["'link.mass' = 'heavy', expected a number"]),
    ("output-raises-at-derivation", ["simulate", "bad_output.py", *SIM], {}, 2,
     ["bad_output.py line", "in <lambda>", "AttributeError"]),
    ("force-law-raises-at-derivation", ["simulate", "law_keyerr.py", *SIM], {}, 2,
     ["law_keyerr.py line 9 in <lambda>", "KeyError: 'k'"]),
    ("sid-in-model-file-too-large", ["info", "huge_sid_model.py"], {}, 2,
     ["model 'flex' is invalid", "plate.sid: could not load SID data", "huge.npz",
      "8000000000000 bytes"]),
    # the model reference and its arguments
    ("model-file-missing", ["info", "nowhere.py"], {}, 2, ["model file 'nowhere.py' not found"]),
    ("unknown-model-name", ["info", "no_such_model"], {}, 2,
     ["unknown model 'no_such_model'", "pendulum"]),
    ("model-arg-without-value", ["info", "pendulum", "--model-arg", "length"], {}, 2,
     ["--model-arg 'length': expected KEY=VALUE"]),
    ("model-arg-not-a-number", ["info", "pendulum", "--model-arg", "length=long"], {}, 2,
     ["--model-arg length=long"]),
    ("model-arg-unknown", ["info", "pendulum", "--model-arg", "colour=red"], {}, 2,
     ["--model-arg colour", "length, mass"]),
    ("set-without-number", ["simulate", "pendulum", "--set", "link.mass=heavy", *SIM], {}, 2,
     ["--set 'link.mass=heavy': expected NAME=NUMBER"]),
    ("set-unknown-parameter", ["simulate", "pendulum", "--set", "link.colour=1", *SIM], {}, 2,
     ["link.colour"]),
    # output paths, refused before any work
    ("audit-out-under-a-file", ["audit", "pendulum", "--out", "a_file/audit"], {}, 2,
     ["--out a_file/audit: is under the file a_file, expected a folder"]),
    ("audit-out-is-a-file", ["audit", "pendulum", "--out", "a_file"], {}, 2,
     ["--out a_file: is a file, expected a folder"]),
    ("audit-out-not-creatable", ["audit", "pendulum", "--out", "/proc/modeler-audit"], {}, 2,
     ["--out /proc/modeler-audit: cannot write there", "choose a writable folder"]),
    ("audit-json-is-a-folder", ["audit", "pendulum", "--json", "a_folder"], {}, 2,
     ["--json a_folder: is a folder, expected a file name"]),
    ("audit-h-above-t-end", ["audit", "pendulum", "--out", "a", "--h", "2"], {}, 2,
     ["--t-end 1 and --h 2", "h <= t_end"]),
    ("generate-out-is-a-file", ["generate", "pendulum", "--backend", "numpy", "--out",
                                "a_file"], {}, 2, ["--out a_file: is a file"]),
    ("generate-out-under-a-file", ["generate", "pendulum", "--out", "a_file/gen"], {}, 2,
     ["--out a_file/gen: is under the file a_file"]),
    ("sid-build-out-is-a-folder", sid_build("eye12.mtx", out="a_folder"), {}, 2,
     ["--out a_folder: is a folder"]),
    # SID files: headers checked before anything is allocated
    ("sid-header-claims-8-TB", ["sid", "info", "huge.npz"], {}, 2,
     ["huge.npz: invalid SID file", "Me: expected data for its shape within the file",
      "(1000000, 1000000)"]),
    ("sid-deflated-header-claims-8-TB", ["sid", "info", "bomb.npz"], {}, 2,
     ["bomb.npz: invalid SID file", "Me: expected"]),
    ("sid-pickled-member", ["sid", "info", "pickled.npz"], {}, 2,
     ["Ke: expected plain numbers or text, got pickled object arrays (refused)"]),
    ("sid-missing-field", ["sid", "info", "no_Ke.npz"], {}, 2,
     ["Ke: expected present, got missing"]),
    ("sid-foreign-member", ["sid", "info", "extra.npz"], {}, 2,
     ["readme.txt: expected an .npy array member"]),
    ("sid-text-matrix", ["sid", "info", "text_Me.npz"], {}, 2, ["Me: expected a numeric array"]),
    ("sid-not-a-zip", ["sid", "info", "garbage.npz"], {}, 2,
     ["garbage.npz: not an SID file", "neither a zip archive nor NumPy data"]),
    ("sid-missing-file", ["sid", "info", "missing.npz"], {}, 2,
     ["missing.npz: cannot read SID file", "No such file"]),
    # FE files: Matrix Market headers checked before reading
    ("mtx-header-claims-10^12-values", sid_build("huge.mtx"), {}, 2,
     ["huge.mtx: the header claims 1000000 x 1000000", "more than the file's"]),
    ("mtx-complex", sid_build("complex.mtx"), {}, 2, ["complex.mtx: expected a real matrix"]),
    ("mtx-wrong-size-for-nodes", sid_build("eye6.mtx"), {}, 2,
     ["eye6.mtx: expected shape (12, 12)", "says (6, 6)"]),
    # environment variables
    ("jobs-not-a-number", ["simulate", "pendulum", *SIM], {"MODELER_JOBS": "abc"}, 2,
     ["MODELER_JOBS='abc': expected a whole number of compiler processes >= 1"]),
    ("jobs-zero", ["simulate", "pendulum", *SIM], {"MODELER_JOBS": "0"}, 2,
     ["MODELER_JOBS='0'"]),
    ("cflags-unbalanced-quote", ["simulate", "pendulum", *SIM, "--backend", "c"],
     {"MODELER_CFLAGS": '-O2 "-march'}, 2,
     ["MODELER_CFLAGS='-O2 \"-march': no closing quotation", "split like shell words"]),
    ("runtime-cflags-trailing-escape", ["simulate", "pendulum", *SIM, "--backend", "c"],
     {"MODELER_RUNTIME_CFLAGS": "-O3 \\"}, 2, ["MODELER_RUNTIME_CFLAGS="]),
    ("cc-not-found", ["simulate", "pendulum", *SIM, "--backend", "c"],
     {"CC": "no-such-compiler-7"}, 2,
     ["CC='no-such-compiler-7': no such program on PATH", "--backend numpy"]),
]


@pytest.fixture()
def folder(tmp_path, monkeypatch):
    write_files(tmp_path)
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize("argv,env,code,parts", [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_fault_is_one_clear_error(folder, capsys, monkeypatch, argv, env, code, parts):
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    with pytest.raises(SystemExit) as info:
        main(argv)
    err = capsys.readouterr().err
    assert info.value.code == code, err
    assert err.startswith("modeler: error: ") and "Traceback" not in err, err
    for part in parts:
        assert part in err, (part, err)
    assert not (folder / "r" / "results.csv").exists()   # refused before the run


def test_a_bug_of_modeler_is_an_internal_error_and_debug_shows_it(folder, capsys,
                                                                  monkeypatch):
    from modeler.cli import info

    def broken(model):
        raise RuntimeError("a bug\nwith a second line")

    monkeypatch.setattr(info, "describe", broken)
    with pytest.raises(SystemExit) as exc:
        main(["info", "pendulum"])
    err = capsys.readouterr().err
    assert exc.value.code == 1
    assert err == ("modeler: internal error: RuntimeError: a bug (run with --debug for the "
                   "traceback)\n")
    with pytest.raises(SystemExit) as exc:
        main(["--debug", "info", "pendulum"])
    err = capsys.readouterr().err
    assert exc.value.code == 1 and err.startswith("Traceback (most recent call last)")
    assert "in broken" in err and err.endswith("(run with --debug for the traceback)\n")


@pytest.mark.parametrize("signal_name,code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_an_interrupted_run_exits_with_the_signals_code(folder, capsys, monkeypatch,
                                                        signal_name, code):
    from modeler.cli import info
    from modeler.runtime import Interrupted

    def stopped(model):
        exc = Interrupted(signal_name, 1.25, 1250)
        exc.results_path = "results/pendulum/results.csv"
        raise exc

    monkeypatch.setattr(info, "describe", stopped)
    with pytest.raises(SystemExit) as exc:
        main(["info", "pendulum"])
    assert exc.value.code == code
    assert capsys.readouterr().err == (
        f"modeler: interrupted by {signal_name} at t = 1.25 s (step 1250); results so far "
        "in results/pendulum/results.csv\n")


def test_ctrl_c_outside_a_run_exits_130(folder, capsys, monkeypatch):
    from modeler.cli import info

    def interrupted(model):
        raise KeyboardInterrupt

    monkeypatch.setattr(info, "describe", interrupted)
    with pytest.raises(SystemExit) as exc:
        main(["info", "pendulum"])
    assert exc.value.code == 130
    assert capsys.readouterr().err == "modeler: interrupted by SIGINT\n"


def test_an_unwritable_file_after_the_run_is_a_failed_run(folder, capsys, monkeypatch):
    from modeler.cli import info

    def disk_full(model):
        raise OSError(28, "No space left on device", "results/x.csv")

    monkeypatch.setattr(info, "describe", disk_full)
    with pytest.raises(SystemExit) as exc:
        main(["info", "pendulum"])
    err = capsys.readouterr().err
    assert exc.value.code == 1
    assert err.startswith("modeler: error: No space left on device: results/x.csv; check")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_out_folder(folder, capsys):
    (folder / "ro").mkdir(mode=0o555)
    with pytest.raises(SystemExit) as exc:
        main(["audit", "pendulum", "--out", "ro/audit"])
    assert exc.value.code == 2 and "--out ro/audit: cannot write there" in (
        capsys.readouterr().err)


# ------------------------------------------------------------------ real processes
def modeler(args, cwd, env=None, **kw) -> subprocess.CompletedProcess:
    full = {**os.environ, **(env or {})}
    return subprocess.run([sys.executable, "-m", "modeler", *args], cwd=cwd, env=full,
                          capture_output="stdout" not in kw, text=True, timeout=120, **kw)


PROCESS_CASES = [
    ("keyerror-in-model", ["info", "keyerr.py"], {}, 2,
     "keyerr.py line 3 in model(): KeyError: 'missing_key'"),
    ("jobs-not-a-number", ["simulate", "pendulum", *SIM], {"MODELER_JOBS": "abc"}, 2,
     "MODELER_JOBS='abc'"),
    ("cflags-unbalanced-quote", ["simulate", "pendulum", *SIM, "--backend", "c"],
     {"MODELER_CFLAGS": "'-O2"}, 2, "MODELER_CFLAGS=\"'-O2\": no closing quotation"),
    ("audit-out-not-creatable", ["audit", "pendulum", "--out", "/proc/modeler-audit"], {}, 2,
     "--out /proc/modeler-audit: cannot write there"),
    ("sid-header-claims-8-TB", ["sid", "info", "huge.npz"], {}, 2, "(1000000, 1000000)"),
]


@pytest.mark.parametrize("argv,env,code,part", [c[1:] for c in PROCESS_CASES],
                         ids=[c[0] for c in PROCESS_CASES])
def test_fault_in_a_real_process(folder, argv, env, code, part):
    proc = modeler(argv, folder, env)
    assert proc.returncode == code, proc.stderr
    assert "Traceback" not in proc.stderr and proc.stderr.startswith("modeler: error: ")
    assert part in proc.stderr, proc.stderr


def test_debug_prints_the_traceback_in_a_real_process(folder):
    proc = modeler(["--debug", "info", "keyerr.py"], folder)
    assert proc.returncode == 2
    assert proc.stderr.startswith("Traceback (most recent call last)")
    assert 'keyerr.py", line 3, in model' in proc.stderr
    assert proc.stderr.rstrip().splitlines()[-1].startswith("modeler: error: keyerr.py line 3")


def _closed_pipe():
    read, write = os.pipe()
    os.close(read)                 # no reader from the start: the first write fails
    return write


@pytest.mark.parametrize("argv", [["info", "pendulum"],
                                  ["simulate", "pendulum", *SIM, "--h", "5e-3"]],
                         ids=["info", "simulate"])
def test_a_closed_stdout_is_silent_and_exits_141(folder, argv):
    write = _closed_pipe()
    try:
        proc = subprocess.run([sys.executable, "-m", "modeler", *argv], cwd=folder,
                              stdout=write, stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write)
    assert proc.returncode == 141 and proc.stderr == "", proc.stderr
    if argv[0] == "simulate":        # the results are written before anything is printed
        assert (folder / "r" / "results.csv").stat().st_size > 0


def test_help_documents_the_exit_codes(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    out = capsys.readouterr().out
    assert exc.value.code == 0
    for line in ("0    success", "1    the run failed", "2    bad input", "130  interrupted",
                 "141  stdout was closed", "--debug"):
        assert line in out, line
