"""`bench steps`: exact's events at each sub-frame step, on the first frames of a real paper sample."""

from eventkubric.bench.steps import run_benchmark


def test_steps_bench_cuts_the_first_frames_of_the_full_clip_ever_finer():
    result = run_benchmark(quick=True)
    (sample,) = result["samples"]
    # the first frames move as in the 96-frame clip (under a pixel per interval at 32²), not the whole
    # camera path squeezed into 3 frames
    assert len(sample["max_motion_px_per_interval"]) == result["frames"] - 1
    assert max(sample["max_motion_px_per_interval"]) < 1.0
    coarse, fine = (sample["steps"][key] for key in ("0.5", "0.25"))
    assert fine["output_frames"] > coarse["output_frames"] and fine["events_over_finest"] == 1.0
    assert coarse["events"] > 0 and coarse["stream_share_of_render"] > 0
