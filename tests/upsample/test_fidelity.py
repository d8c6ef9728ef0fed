"""Event-fidelity metrics on hand-made streams, and a tiny real `bench fidelity` run."""

import numpy as np

from eventkubric.events.eventarray import make_events
from eventkubric.upsample.fidelity import event_fidelity, time_histogram
from eventkubric.upsample.fidelity_bench import SCENES, VARIANTS, run_fidelity

KEYS = np.array([0, 800, 1600])


def _events(t, x, p):
    n = len(t)
    return make_events(np.asarray(x, np.uint16), np.zeros(n, np.uint16), np.asarray(t, np.int64),
                       np.asarray(p, np.int8))


def test_time_histogram_bins_each_event_inside_its_interval():
    events = _events([50, 150, 800, 850, 1600], [0] * 5, [1] * 5)  # an event at a keyframe ends its interval
    assert time_histogram(events, KEYS).tolist() == [0.4, 0.2, 0, 0, 0, 0, 0, 0.4]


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
    variants = {name: VARIANTS[name] for name in ("rife_midpoint", "exact", "linear")}
    result = run_fidelity(size=24, keyframes=2, scenes=SCENES[:1], variants=variants, samples=2)
    scene = result["scenes"]["linear"]
    assert result["default"] == "rife_midpoint" and set(scene["variants"]) == set(variants)
    for scores in scene["variants"].values():
        assert scores["dense_events"] > 0 and len(scores["time_histogram"]) == 8
        assert len(scores["psnr_db_per_t"]) == 7 and scores["seconds_per_output_frame"] >= 0
