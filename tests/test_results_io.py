"""Results files (issue 22): a Camry DLC streamed to Parquet and to CSV reads back through
modeler.results.load with identical values, units and metadata; Parquet streams in row
groups; Result.to_pandas and Result.units."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from modeler.cli import main
from modeler.loader import load_model
from modeler.pipeline import build, simulate
from modeler.results import channel_set, load, run_metadata, sidecar
from modeler.runtime import RuntimeOptions
from modeler.runtime import formats
from modeler.runtime.formats import write_table
from modeler.runtime.rows import StreamLog

CAMRY = Path(__file__).resolve().parent.parent / "models" / "camry2012"


@pytest.mark.xdist_group("camry")
def test_camry_dlc_parquet_and_csv_read_back_identical(tmp_path):
    """0.5 s of the DLC with every channel group streamed to a .parquet file reads back
    with every value and unit, its default columns equal to the logged states; the table
    written to a .csv (and its units JSON) reads back identical to the last bit."""
    sys.path.insert(0, str(CAMRY))
    import model as camry

    built = build(load_model("camry2012", {"flexible": "true"}), "c", "modal")
    params = built.parameters({"maneuver_id": 1.0})
    options = RuntimeOptions(h=1e-3, t_end=0.5, static_start=True,
                             **camry.simulation_defaults({})["runtime"])
    channels = channel_set(built, params, "all")
    path = tmp_path / "dlc.parquet"
    rows = StreamLog(built.meta, path, channels=channels,
                     metadata=run_metadata(built, params, options, "all"),
                     finish_on_close=False)
    res = simulate(built, params, options, rows=rows)
    rows.finish(run_metadata(built, params, options, "all", res.summary()))
    pq = load(path)
    cs = load(write_table(pq, tmp_path / "dlc.csv"))
    assert list(pq.data) == list(cs.data) == channels.names and len(pq.data) > 600
    assert pq.units == cs.units == channels.units and pq.frames == cs.frames
    for name in pq.data:
        np.testing.assert_array_equal(pq.data[name], cs.data[name], err_msg=name)
    assert pq.units["car_body.ax"] == "m/s^2" and pq.units["car_body.e1"] == "kg^0.5 m"
    assert pq.units["tire_fl.Fz"] == "N" and pq.frames["car_body.wx_B"] == "car_body"
    assert pq.units["hub_fl.wheel_fl.Tx_B"] == "N m"
    np.testing.assert_array_equal(pq.t, res.t)
    cog = built.meta.bodies[0]
    np.testing.assert_array_equal(pq.column(f"{cog.name}.rx"), res.x[:, cog.x[0]])
    np.testing.assert_array_equal(pq.column(f"{cog.name}.vz"), res.z[:, cog.z[0] + 2])
    np.testing.assert_array_equal(pq.column("speed"), res.y[:, 0])
    # the run's in-memory table: the same channels (computed in other blocks: round-off)
    mem = res.table()
    for name in ("car_body.yaw", "hub_fl.wheel_fl.Fz", "tire_rr.sy", "car_body.e3"):
        np.testing.assert_allclose(mem.column(name), pq.column(name), rtol=1e-9,
                                   atol=1e-12 * np.abs(pq.column(name)).max())
    # metadata: model, parameters by name, options, versions, the summary
    for meta in (pq.metadata, cs.metadata):
        assert meta["model"] == "camry2012" and meta["backend"] == "c"
        assert meta["parameters"]["maneuver_id"] == 1.0
        assert len(meta["parameters"]) == built.meta.n_p
        assert meta["options"]["refactor_every"] == 3 and meta["options"]["t_end"] == 0.5
        assert meta["versions"]["pyarrow"] and meta["summary"]["status"] == "ok"
        assert meta["log"] == ["bodies", "accelerations", "reactions", "elements", "elastic",
                               "tires"]
    assert pq.metadata["summary"]["steps"] == 500


def test_parquet_streams_in_row_groups_and_to_pandas(tmp_path, monkeypatch):
    """A run longer than one row group writes several (bounded memory while it runs);
    Result.units and Result.to_pandas give the same table as the file. Row groups of 1024
    rows instead of 16384: the same code path in a sixteenth of the steps."""
    import pyarrow.parquet as papq

    monkeypatch.setattr(formats, "ROW_GROUP_ROWS", 1024)
    built = build(load_model("pendulum"), "numpy")
    params = built.parameters()
    options = RuntimeOptions(h=1e-3, t_end=2.5 * formats.ROW_GROUP_ROWS * 1e-3)
    path = tmp_path / "p.parquet"
    rows = StreamLog(built.meta, path, keep_every=50,
                     channels=channel_set(built, params, "bodies"))
    res = simulate(built, params, options, rows=rows)
    assert papq.ParquetFile(path).num_row_groups == 3
    tab = load(path)
    assert len(tab.t) == options.n_steps + 1 and tab.metadata == {}
    df = res.to_pandas()                     # the rows kept in memory: every 50th
    assert len(df) == len(res.t) < len(tab.t) / 40
    np.testing.assert_array_equal(df["link.yaw"].to_numpy(),
                                  tab.column("link.yaw")[::50][:len(df) - 1].tolist()
                                  + [tab.column("link.yaw")[-1]])
    assert res.units == tab.units and df.attrs["units"]["link.wy_B"] == "rad/s"
    assert res.column("link.pitch")[-1] == tab.column("link.pitch")[-1]


def test_cli_writes_parquet_and_csv_with_units_sidecar(tmp_path, capsys):
    """modeler simulate --out .parquet / .csv: the same table; the CSV's units JSON."""
    for suffix in (".parquet", ".csv"):
        assert main(["simulate", "pendulum", "--backend", "numpy", "--t-end", "0.2",
                     "--log", "bodies,reactions", "--no-plot",
                     "--out", str(tmp_path / f"r{suffix}")]) == 0
    out = capsys.readouterr().out
    assert "r.units.json" in out
    a, b = load(tmp_path / "r.parquet"), load(tmp_path / "r.csv")
    assert list(a.data) == list(b.data) and a.units == b.units
    for name in a.data:
        np.testing.assert_array_equal(a.data[name], b.data[name])
    side = json.loads(sidecar(tmp_path / "r.csv").read_text())
    assert side["units"]["hinge.link.Fz"] == "N" and side["metadata"]["summary"]["steps"] == 200
    assert a.metadata["summary"] == b.metadata["summary"] | {
        k: a.metadata["summary"][k] for k in ("wall_s", "rtf")}
    assert a.metadata["options"]["h"] == 1e-3 and a.metadata["log"] == ["bodies", "reactions"]
