"""Every output says what made it: the export's metadata (Parquet) or sidecar (CSV), the JSON's
format, legends and recordings flown with overrides, and a tuned variant beside its controller
(one hue, another line style)."""

import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.csv as pcsv
import pyarrow.parquet as pq
import pytest

from quadmfc import scenario
from quadmfc.flight import sim
from quadmfc.outputs import export, outfile, plots, style, sweepplot
from quadmfc.versions import FORMAT, versions

SETS = ["duration_s=0.3", 'controller.pd_tuned={kind="pd", kp=[5.0, 5.0, 7.0]}']


@pytest.fixture(scope="module")
def tuned():
    """setpoint flown 0.3 s by pd and a variant of it named pd_tuned, and the note of what was
    flown differently from the file."""
    s = scenario.load("setpoint", SETS)
    note = ", ".join(scenario.differences(s, scenario.load("setpoint")))
    return [sim.fly(s, "pd"), sim.fly(s, "pd_tuned"), sim.fly(s, "ipd")], note


def _meta(table_meta: dict, logs, parsed: bool = False) -> None:
    """The provenance keys: text in Parquet's metadata, JSON values in the CSV's sidecar."""
    def value(key):
        v = table_meta[key]
        return v if parsed else json.loads(v)

    assert value("quadmfc.format") == FORMAT == 1
    assert value("quadmfc.overrides") == SETS
    assert value("quadmfc.versions") == versions()
    # the resolved scenario as TOML that loads back to the scenario flown
    again = Path(os.environ.get("TMPDIR", "/tmp")) / f"quadmfc-meta-{os.getpid()}.toml"
    again.write_text(table_meta["quadmfc.scenario"], encoding="utf-8")
    try:
        back = scenario.load(str(again))
    finally:
        again.unlink()
    assert scenario.differences(back, logs[0].scenario) == []
    assert back.duration_s == 0.3 and back.controller["pd_tuned"].params.kp == (5.0, 5.0, 7.0)


def test_parquet_carries_format_scenario_overrides_and_versions(tmp_path, tuned):
    logs, _ = tuned
    path = export.export(logs, tmp_path / "x.parquet", SETS)
    meta = {k.decode(): v.decode() for k, v in pq.read_schema(path).metadata.items()}
    _meta(meta, logs)
    assert list(tmp_path.iterdir()) == [path]  # no sidecar for Parquet


def test_csv_has_a_sidecar_with_the_same_and_the_columns(tmp_path, tuned):
    logs, _ = tuned
    path = export.export(logs, tmp_path / "x.csv", SETS)
    side = json.loads(export.sidecar(path).read_text())
    _meta(side, logs, parsed=True)
    assert [c["name"] for c in side["columns"]] == pcsv.read_csv(path).column_names
    assert {c["name"]: c["unit"] for c in side["columns"]}["ref_pos_x_m"] == "m"


def test_a_csv_that_fails_leaves_no_sidecar_beside_the_old_one(tmp_path, tuned, monkeypatch):
    logs, _ = tuned
    path = tmp_path / "x.csv"
    path.write_text("old")
    real = outfile.replacing

    def full(p):
        if Path(p).suffix == ".csv":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(p)

    monkeypatch.setattr(export, "replacing", full)
    with pytest.raises(OSError):
        export.export(logs, path, SETS)
    assert path.read_text() == "old" and not export.sidecar(path).exists()


def test_run_json_has_the_format_and_the_export_the_sets(tmp_path):
    out = subprocess.run([sys.executable, "-m", "quadmfc", "run", "setpoint", "--set",
                          "duration_s=0.3", "--no-record", "--json", "r.json", "--export",
                          "r.parquet", "-q"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads((tmp_path / "r.json").read_text())["format"] == 1
    meta = pq.read_schema(tmp_path / "r.parquet").metadata
    assert json.loads(meta[b"quadmfc.overrides"]) == ["duration_s=0.3"]


@pytest.mark.parametrize("names, same", [
    (["pd", "pd_tuned"], True), (["pid", "ipd", "pid_tuned"], True),
    (["lee_tuned", "lee"], True), (["pd", "ipd"], False), (["_tuned", "pd"], False),
])
def test_a_tuned_variant_shares_its_controllers_hue(names, same):
    colors = style.colors(names)
    assert (colors[0] == colors[-1]) is same
    assert style.linestyles(names) == ["--" if n.endswith("_tuned") and n != "_tuned" else "-"
                                       for n in names]
    rec = style.recording_colors(names)
    for n, c, r in zip(names, colors, rec, strict=True):
        if style.is_variant(n):  # darker, same hue: every channel scaled by one factor
            assert r != c
            np.testing.assert_allclose(np.array(r), np.array(c) * (1 - style.VARIANT_DARKER),
                                       atol=0.5)
        else:
            assert r == c


def test_figure_lines_and_legend_entries_say_variant_and_overrides(tuned):
    logs, note = tuned
    fig = plots.build(logs, note)
    lines = {ln.get_label(): ln for ln in fig.axes[0].get_lines()}
    assert lines["pd"].get_color() == lines["pd_tuned"].get_color()
    assert lines["pd"].get_linestyle() == "-" and lines["pd_tuned"].get_linestyle() == "--"
    assert lines["ipd"].get_color() != lines["pd"].get_color()
    legend = fig.legends[0]
    texts = [t.get_text() for t in legend.get_texts()]
    assert texts == ["reference", "pd \u2020", "pd_tuned \u2020", "ipd \u2020"]
    assert legend.get_title().get_text() == f"\u2020 flown with {note}"
    assert "duration_s=0.3" in note
    plain = [t.get_text() for t in plots.build(logs).legends[0].get_texts()]
    assert plain == ["reference", "pd", "pd_tuned", "ipd"]


def test_sweep_figure_dashes_the_variant():
    import pyarrow as pa

    class D:  # what sweepplot reads of a sweep's definition
        scenario, sets, metrics = "hover", (), ("rmse.3d",)
        axes = (type("A", (), {"key": "k", "kind": "grid"})(),)

    rows = [{"controller": c, "k": k, "rmse_3d": 0.1 * k, "status": "ok"}
            for c in ("pd", "pd_tuned") for k in (1.0, 2.0)]
    fig = sweepplot.build(pa.Table.from_pylist(rows), D())
    lines = {ln.get_label(): ln for ln in fig.axes[0].get_lines()}
    assert lines["pd"].get_color() == lines["pd_tuned"].get_color()
    assert (lines["pd"].get_linestyle(), lines["pd_tuned"].get_linestyle()) == ("-", "--")
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["pd", "pd_tuned"]
    D.sets = ("duration_s=2.0",)
    legend = sweepplot.build(pa.Table.from_pylist(rows), D()).legends[0]
    assert [t.get_text() for t in legend.get_texts()] == ["pd \u2020", "pd_tuned \u2020"]
    assert legend.get_title().get_text() == "\u2020 flown with duration_s=2.0"
