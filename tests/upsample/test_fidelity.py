"""Event-fidelity metrics on hand-made streams, and a tiny real `bench fidelity` run."""

import numpy as np
import pytest

from eventkubric.bench.fidelity import (MIN_DENSE_FACTOR, SCENES, VARIANTS, _radiance_stream, _scene_config,
                                        keyframes_from_dense, render_clip, run_fidelity, score_half_rate,
                                        stream_events)
from eventkubric.bench.fidelity_metrics import event_fidelity, reverses_polarity, tenth_ratios, time_histogram
from eventkubric.events.eventarray import make_events

KEYS = np.array([0, 800, 1600])


def _events(t, x, p):
    n = len(t)
    return make_events(np.asarray(x, np.uint16), np.zeros(n, np.uint16), np.asarray(t, np.int64),
                       np.asarray(p, np.int8))


def test_time_histogram_bins_each_event_inside_its_interval():
    events = _events([50, 150, 800, 850, 1600], [0] * 5, [1] * 5)  # an event at a keyframe ends its interval
    assert time_histogram(events, KEYS).tolist() == [0.4, 0.2, 0, 0, 0, 0, 0, 0.4]


def test_reversals_are_counted_per_pixel_in_time_order():
    events = _events([10, 20, 30, 40, 50, 60], [0, 1, 0, 0, 1, 1], [1, 1, -1, -1, 1, -1])
    assert reverses_polarity(events, 2).tolist() == [False, False, True, False, False, True]


def test_tenth_ratios_locate_a_late_burst_in_the_reversing_events():
    truth = _events([40 + 80 * k for k in range(10)], [0] * 10, [1, -1] * 5)  # one per tenth, all reversing
    late = _events([40 + 80 * k for k in range(8)] + [770, 790], [0] * 10, [1, -1] * 5)  # tenths 8, 9 -> 9
    ratios = tenth_ratios(late, truth, KEYS, 1)
    assert ratios["tenth_ratio"] == [1.0] * 8 + [0.0, 2.0]
    assert ratios["tenth_ratio_reversing"] == [None] + [1.0] * 7 + [0.0, 2.0]  # a pixel's first event continues
    assert ratios["tenth_ratio_continuing"] == [1.0] + [None] * 9 and ratios["reversing_share"] == 0.9


def test_identical_streams_score_perfectly_and_shifted_ones_do_not():
    truth = _events([100, 300, 900, 1500], [0, 1, 2, 3], [1, -1, 1, -1])
    same = event_fidelity(truth, truth, KEYS, 1, 4)
    assert same["count_ratio"] == 1 and same["interval_count_l1"] == 0 and same["time_histogram_l1"] == 0
    assert same["pixel_correlation_pos"] == same["pixel_correlation_neg"] == 1.0
    late = _events([700, 700, 1500, 1550], [0, 1, 2, 3], [1, -1, 1, -1])  # same pixels, wrong times
    score = event_fidelity(late, truth, KEYS, 1, 4)
    assert score["count_ratio"] == 1 and score["pixel_correlation_pos"] == 1.0
    assert score["time_histogram_l1"] > 0.5 and score["interval_count_l1"] == 0


def test_tiny_bench_scores_every_variant_against_the_dense_render():
    variants = {name: VARIANTS[name] for name in ("rife_midpoint", "exact", "exact_half_step", "linear")}
    result = run_fidelity(size=24, keyframes=2, scenes=SCENES[:1], variants=variants, samples=2)
    scene = result["scenes"]["linear"]
    assert result["default"] == "exact" and set(scene["variants"]) == set(variants)
    exact, half_step = scene["variants"]["exact"], scene["variants"]["exact_half_step"]
    assert half_step["interpolated_frames"] > exact["interpolated_frames"]  # twice the sub-frames, less the cap
    half_rate = scene["dense_half_rate"]  # the truth's own even frames: fewer frames, the same keyframes
    assert half_rate["dense_events"] == exact["dense_events"] and 0 < half_rate["events"]
    floor = scene["noise_floor"]  # another sampling seed: render noise alone
    steps = scene["dense_factor"] - 1  # dense frames inside each keyframe interval
    assert 0 < floor["count_ratio"] and floor["pixel_correlation_pos"] < 1.0 and len(floor["psnr_db_per_t"]) == steps
    for scores in scene["variants"].values():
        assert scores["dense_events"] > 0 and len(scores["time_histogram"]) == 8
        assert len(scores["psnr_db_per_t"]) == steps and scores["seconds_per_output_frame"] >= 0


def test_half_rate_truth_misses_what_happens_between_its_frames():
    """A flash on the odd dense frames only: the full-rate truth sees it, its half-rate self does not."""
    factor, level = 4, np.full((1, 2, 3), 0.5, np.float32)
    radiance = np.stack([level * (np.e if i % 2 else 1.0) for i in range(factor + 1)])
    times = np.arange(factor + 1, dtype=np.int64) * 5208
    still = np.zeros((factor + 1, 1, 2, 2), np.float32)  # the dense render's flows, read but not used here
    dense = {"timestamps": times, "radiance": radiance, "forward_flow": still, "backward_flow": still,
             "depth": np.ones((factor + 1, 1, 2), np.float32)}
    cfg = _scene_config(24, 2, [])
    truth, _, _ = stream_events(_radiance_stream(dense), cfg, 0)
    scores = score_half_rate(dense, truth, cfg, 0, times[[0, -1]])
    assert scores["dense_events"] >= 2 * 2 * 2  # up and down, twice, on both pixels
    assert scores["events"] == 0 and scores["count_ratio"] == 0


def test_bench_keyframes_are_the_dense_frames_with_the_keyframe_flows(tmp_path):
    """The bench takes keyframe images from its dense render: they must be what a 48 fps render gives."""
    import h5py

    cfg = _scene_config(24, 2, SCENES[2][2])
    seed = SCENES[2][1]
    render_clip(cfg, tmp_path / "keys.h5", seed, cfg.render.fps, 2)
    render_clip(cfg, tmp_path / "dense.h5", seed, MIN_DENSE_FACTOR * cfg.render.fps, MIN_DENSE_FACTOR + 1)
    render_clip(cfg, tmp_path / "data.h5", seed, cfg.render.fps, 2, passes="annotations")
    with h5py.File(tmp_path / "keys.h5") as keys, h5py.File(tmp_path / "dense.h5") as dense, \
            h5py.File(tmp_path / "data.h5") as data:
        built = keyframes_from_dense(dense["frames"], data["frames"])
        for name, array in built.items():
            assert np.array_equal(array, keys["frames"][name][:]), name
        assert np.abs(keys["frames"]["forward_flow"][0]).max() > 0.1  # something moves


def test_bench_truth_is_rendered_with_samples_that_keep_its_noise_small(tmp_path):
    """Two renders of the same motion with other sampling seeds differ by the truth's render noise, which
    makes events no interpolation can reproduce. At the bench's size and samples that noise is small next
    to the 0.16-0.34 contrast thresholds (MAE 0.024); at the former 64² and 16 samples it was not (0.058),
    nor at 64² and 64 (0.036)."""
    import h5py

    from eventkubric.bench.fidelity import BENCH_SAMPLES, BENCH_SIZE, RESEEDED_CYCLES_SEED
    from eventkubric.bench.interpolator_scores import log_luminance_mae

    _, seed, overrides = SCENES[2]
    cfg = _scene_config(BENCH_SIZE, BENCH_SAMPLES, overrides)
    render_clip(cfg, tmp_path / "a.h5", seed, cfg.render.fps, 2, passes="beauty")
    render_clip(cfg, tmp_path / "b.h5", seed, cfg.render.fps, 2, passes="beauty",
                cycles_seed=RESEEDED_CYCLES_SEED)
    with h5py.File(tmp_path / "a.h5") as a, h5py.File(tmp_path / "b.h5") as b:
        noise = [log_luminance_mae(np.asarray(x, np.float32), np.asarray(y, np.float32))
                 for x, y in zip(a["frames"]["radiance"], b["frames"]["radiance"])]
    assert max(noise) < 0.035, noise


def test_the_dense_truth_moves_at_most_a_pixel_between_its_frames(tmp_path):
    """The truth must itself meet the pipeline's criterion: the panning scene moves ~11 px per keyframe
    interval at 64², so 8 dense frames per interval (1.4 px apart) would miss what its pixels cross."""
    import h5py

    from eventkubric.bench.fidelity import dense_factor

    _, seed, overrides = SCENES[1]  # panning
    cfg = _scene_config(64, 1, overrides)
    keyframes = 6  # as the bench: the camera's path spans the clip, so its length sets the speed
    render_clip(cfg, tmp_path / "keys.h5", seed, cfg.render.fps, keyframes, passes="annotations")
    with h5py.File(tmp_path / "keys.h5") as keys:
        factor = dense_factor(keys["frames"])
    assert factor == 16  # a power of two above the minimum of 8
    for n, name in ((factor, "dense.h5"), (factor // 2, "half.h5")):
        render_clip(cfg, tmp_path / name, seed, n * cfg.render.fps, n * (keyframes - 1) + 1, passes="annotations")
    with h5py.File(tmp_path / "dense.h5") as dense, h5py.File(tmp_path / "half.h5") as half:
        assert np.linalg.norm(dense["frames"]["forward_flow"][:-1], axis=-1).max() <= 1.0
        assert np.linalg.norm(half["frames"]["forward_flow"][:-1], axis=-1).max() > 1.0


def test_size_scenes_and_variants_choose_what_bench_fidelity_runs(monkeypatch):
    """The options reach run_fidelity (the run itself is the tiny bench above), with the samples per pixel
    that keep the default's samples per frame."""
    from eventkubric.bench import fidelity

    calls = []
    monkeypatch.setattr(fidelity, "run_fidelity", lambda **kwargs: calls.append(kwargs))
    fidelity.run_benchmark(size=128, scenes=["panning", "dynamic"], variants=["exact"])
    (call,) = calls
    assert call["size"] == 128 and call["samples"] == 64 and call["keyframes"] == 6
    assert [name for name, _, _ in call["scenes"]] == ["panning", "dynamic"]
    assert call["variants"] == {"exact": VARIANTS["exact"]}
    assert fidelity.samples_at(fidelity.BENCH_SIZE) == fidelity.BENCH_SAMPLES and fidelity.samples_at(512) == 4


def test_bench_fidelity_options_refuse_other_stages_quick_and_tiny_sizes(capfd):
    from eventkubric.cli import main

    assert main(["bench", "loader", "--size", "128"]) == 2
    assert "--size apply to 'eventkubric bench fidelity' only" in capfd.readouterr().err
    assert main(["bench", "fidelity", "--quick", "--scenes", "linear"]) == 2
    assert "exclude each other" in capfd.readouterr().err
    assert main(["bench", "fidelity", "--size", "8"]) == 2
    assert "--size 8 is too small to score; use at least 16" in capfd.readouterr().err
    assert main(["bench", "fidelity", "--size", "0"]) == 2  # not taken for the default
    assert "--size 0 is too small to score" in capfd.readouterr().err
    with pytest.raises(SystemExit) as exit_info:  # argparse's own refusal of a name it does not offer
        main(["bench", "fidelity", "--scenes", "spinning"])
    assert exit_info.value.code == 2 and "invalid choice: 'spinning'" in capfd.readouterr().err
