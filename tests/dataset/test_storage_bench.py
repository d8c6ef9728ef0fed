"""`eventkubric bench storage` on a given sample file: both formats measured side by side, lossless."""

from __future__ import annotations

import json

from eventkubric.cli import main


def test_bench_storage_reports_both_formats_and_evt3(synthetic_sample, monkeypatch, capsys, tmp_path):
    monkeypatch.setenv("EVENTKUBRIC_STORAGE_SAMPLE", str(synthetic_sample))
    assert main(["bench", "storage", "--quick", "--json", "--out", str(tmp_path / "r.json")]) == 0
    result = json.loads((tmp_path / "r.json").read_text())
    old, new = result["format1"], result["format2"]
    assert old["group_bytes"].keys() == new["group_bytes"].keys() >= {"events", "frames", "tracks"}
    assert "events/x" in old["dataset_bytes"] and "events/pixel_step" in new["dataset_bytes"]
    assert new["file_bytes"] < old["file_bytes"]  # at 32² each frame dataset is mostly its chunks' headers
    assert new["resimulated_events"]["events_stored"] == result["sample"]["num_events"]  # hand-made events:
    assert new["loader_items_per_cpu_s_2workers"] > 0  # not ESIM's, so not re-simulated identically here
    assert result["evt3_faery"]["lossless"] and result["paper_decode_stand_in"] is None
    projection = result["paper_projection_mb"]["format2"]
    assert projection["total_every_annotation"] > projection["total_tracker_profile"] > 0


def test_the_paper_stand_in_is_decoded_losslessly_in_every_layout_side_by_side(monkeypatch, tmp_path):
    from eventkubric.bench import storage
    from tests.helpers.event_streams import esim_stream

    monkeypatch.setitem(storage.PAPER, "num_events", 200_000)
    result = storage.paper_decode(esim_stream(64, 48), 64, 48, tmp_path)
    assert result["stand_in_events"] == 200_000
    for name in ("format1", "ms_blocks", "pixel_runs"):
        assert result[name]["lossless"] and result[name]["window_1ms_cpu_ms"] > 0
    assert result["pixel_runs"]["bytes_per_event"] < result["ms_blocks"]["bytes_per_event"]
