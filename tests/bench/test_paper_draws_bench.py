"""`eventkubric bench paper --samples N`: one real draw at a tiny size through the whole chain and its
pure reference, the summary's statistics, and the option's scope."""

from __future__ import annotations

import h5py
import pytest

from eventkubric.bench.paper_draws import DRAWS, projected_wall_s, run_distribution, summarise
from eventkubric.cli import main
from eventkubric.contract.schema import RGB, RGB_DERIVED
from eventkubric.dataset.checks import check_sample

TINY = ("render.width=32", "render.height=32", "render.samples=4", "render.adaptive_threshold=0",
        "render.adaptive_min_samples=0", "tracks.num_tracks=64")


def test_a_draw_is_measured_through_the_chain_against_its_pure_render(tmp_path):
    result = run_distribution(1, frames=2, overrides=TINY, reference_samples=8, keep=tmp_path)
    (draw,) = result["draws"]
    assert (draw["seed"], draw["index"]) == (DRAWS[0].seed, DRAWS[0].index)
    assert draw["objects"] >= draw["metal_objects"] and draw["hdri"].endswith(".exr") and 0 <= draw["object_share"] <= 1
    assert draw["render_cpu_s_per_frame"] > 0 and draw["projected_cpu_s"] > draw["render_cpu_s_per_frame"] * 95
    cpu, wall = draw["projected_stage_cpu_s"], draw["projected_stage_wall_s"]
    assert cpu["render"] > cpu["upsample"] > 0 and wall["tracks"] > 0 and wall["pack"] > 0
    on_one_core = sum(seconds for stage, seconds in wall.items() if stage not in ("render", "upsample"))
    # render and upsample over both cores, every other stage (and start-up) at its own wall time
    assert draw["projected_wall_min_2_cores"] * 60 >= (cpu["render"] + cpu["upsample"]) / 2 + on_one_core - 3.1  # 0.1 min rounding
    assert 10 < draw["psnr_db"] < 60 and 0.5 < draw["floor_brightness_ratio"] < 1.5
    stored = draw["stored_bytes_per_frame"]
    assert stored["frames/radiance"] > 0 and stored["tracks/points"] > 0 and stored["events_bytes_per_event"] > 0
    layouts = draw["events_bytes_per_event_by_layout"]  # the same events in each layout; gen's is the packed one
    assert set(layouts) == {"ms_blocks", "pixel_runs"}
    assert abs(layouts["pixel_runs"] - stored["events_bytes_per_event"]) < 0.01 * stored["events_bytes_per_event"]
    assert result["summary"]["psnr_db"]["median"] == draw["psnr_db"]
    assert "PROJECTIONS" in result["note"]
    kept = tmp_path / f"seed_{DRAWS[0].seed}_index_{DRAWS[0].index}.h5"
    assert check_sample(kept).ok  # a real render's packed clip: rgb derived from radiance, and valid
    with h5py.File(kept) as h5:
        assert h5[RGB.key].attrs["encoding"] == RGB_DERIVED.name and h5[RGB.key].id.get_storage_size() == 0
        assert stored["frames/rgb"] == 0


def test_the_summary_has_median_p90_and_the_worst_draw():
    draws = [{"render_cpu_s_per_frame": float(k), "projected_wall_min_2_cores": 10.0 * k, "psnr_db": 38.0 + k,
              "events_per_interval": 100 * k, "projected_sample_mb": 50.0 + k, "floor_brightness_ratio": 1 - k / 100,
              "stored_bytes_per_frame": {"frames/rgb": 10.0 * k}, "within_bounds": k > 2,
              "events_bytes_per_event_by_layout": {"ms_blocks": 2.0 + k, "pixel_runs": 1.0 + k}} for k in range(1, 11)]
    out = summarise(draws)
    assert out["render_cpu_s_per_frame"] == {"median": 5.5, "p90": 9.1}
    assert out["psnr_db"]["min"] == 39.0 and out["floor_brightness_bias_max"] == 0.1
    assert out["stored_bytes_per_frame_median"] == {"frames/rgb": 55.0}
    assert out["events_bytes_per_event_by_layout_median"] == {"ms_blocks": 7.5, "pixel_runs": 6.5}
    assert out["all_within_bounds"] is False


@pytest.mark.parametrize("argv, message", [
    (["bench", "render", "--samples", "2"], "--samples applies to 'eventkubric bench paper' only"),
    (["bench", "paper", "--samples", "0"], f"--samples must be in 1..{len(DRAWS)}"),
    (["bench", "paper", "--samples", "2", "--frames", "1"], "--frames must be in 2..96"),
])
def test_bad_samples_or_frames_exit_2_with_one_line(capfd, argv, message):
    assert main(argv) == 2
    err = capfd.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_the_projection_spreads_render_and_upsample_over_the_cores_and_counts_the_rest_at_its_wall():
    """Blender's threads and the upsampler's lanes use both cores; tracks, events and pack one. All CPU over
    the cores (the formula before) had projected seed 11 at 38.8 min when it took 46.2."""
    cpu = {"render": 100.0, "upsample": 20.0, "tracks": 5.0, "pack": 4.0}
    wall = {"render": 52.0, "upsample": 11.0, "tracks": 5.0, "pack": 4.0}
    total_wall = 75.0  # the stages' 72 s plus 3 s of start-up
    assert projected_wall_s(cpu, total_wall, wall) == (100.0 + 20.0) / 2 + (75.0 - 52.0 - 11.0)  # 72.0
    assert projected_wall_s(cpu, total_wall, wall) > sum(cpu.values()) / 2 + 5.0
