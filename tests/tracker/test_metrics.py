"""tap_metrics on hand-built cases (TAP-Vid definitions) and the 256x256 threshold scaling."""

import numpy as np
import pytest
import torch

from eventkubric.errors import InputError
from eventkubric.tracker.evaluate import tapvid_arrays
from eventkubric.tracker.metrics import tap_metrics

T = 5


def _case(num_points=2, query_frame=0):
    rng = np.random.default_rng(0)
    gt = rng.uniform(10, 200, (1, num_points, T, 2))
    queries = np.zeros((1, num_points, 3))
    queries[..., 0] = query_frame
    queries[..., 1] = gt[:, :, query_frame, 1]  # (t, y, x)
    queries[..., 2] = gt[:, :, query_frame, 0]
    occluded = np.zeros((1, num_points, T), dtype=bool)
    return queries, occluded, gt


def test_perfect_prediction_scores_one_everywhere():
    queries, occluded, gt = _case(3)
    occluded[0, 1, 3:] = True
    m = tap_metrics(queries, occluded, gt, occluded.copy(), gt.copy())
    for key, value in m.items():
        assert value.shape == (1,)
        assert value[0] == pytest.approx(1.0), key


def test_occluded_points_predicted_visible_are_false_positives():
    queries, occluded, gt = _case(2)
    occluded[0, 1, 1:] = True  # point 1 hidden after its query; point 0 visible throughout
    pred_occluded = np.zeros_like(occluded)  # everything predicted visible, positions exact
    m = tap_metrics(queries, occluded, gt, pred_occluded, gt.copy())
    # scored: frames 1..4 of each point (8); 4 right visible, 4 occluded-but-visible
    assert m["occlusion_accuracy"][0] == pytest.approx(0.5)
    assert m["pts_within_1"][0] == pytest.approx(1.0)  # position accuracy only counts visible points
    assert m["jaccard_4"][0] == pytest.approx(4 / (4 + 4))
    all_hidden = np.ones_like(occluded)
    m = tap_metrics(queries, all_hidden, gt, pred_occluded, gt.copy())
    assert m["occlusion_accuracy"][0] == 0.0 and m["average_jaccard"][0] == 0.0


def test_three_pixels_off_is_within_4_and_8_but_not_1_or_2():
    queries, occluded, gt = _case(2)
    pred = gt + np.array([1.8, 2.4])  # |error| = 3 px
    m = tap_metrics(queries, occluded, gt, occluded.copy(), pred)
    assert (m["pts_within_1"][0], m["pts_within_2"][0]) == (0.0, 0.0)
    assert (m["pts_within_4"][0], m["pts_within_8"][0], m["pts_within_16"][0]) == (1.0, 1.0, 1.0)
    assert m["jaccard_2"][0] == 0.0 and m["jaccard_4"][0] == 1.0
    assert m["average_jaccard"][0] == pytest.approx(0.6)
    assert m["average_pts_within_thresh"][0] == pytest.approx(0.6)


def test_query_mode_first_ignores_frames_before_the_query_strided_does_not():
    queries, occluded, gt = _case(1, query_frame=2)
    pred = gt.copy()
    pred[0, 0, :3] += 50.0  # wrong before the query and at the query frame itself
    first = tap_metrics(queries, occluded, gt, occluded.copy(), pred, query_mode="first")
    strided = tap_metrics(queries, occluded, gt, occluded.copy(), pred, query_mode="strided")
    assert first["pts_within_16"][0] == 1.0  # only frames 3, 4 are scored
    assert strided["pts_within_16"][0] == pytest.approx(0.5)  # frames 0, 1, 3, 4; the query frame never


def test_per_video_values_and_torch_inputs():
    queries, occluded, gt = _case(2)
    pred = gt.copy()
    pred[0, :, 1:] += 20.0
    batch = [np.concatenate([a, a]) for a in (queries, occluded, gt)]
    pred2 = np.concatenate([gt, pred])
    m = tap_metrics(*[torch.from_numpy(a) for a in batch[:3]], torch.from_numpy(batch[1]),
                    torch.from_numpy(pred2))
    assert m["average_pts_within_thresh"].tolist() == [1.0, 0.0]


def test_bad_inputs_are_rejected():
    queries, occluded, gt = _case(2)
    with pytest.raises(InputError, match="query_mode"):
        tap_metrics(queries, occluded, gt, occluded, gt, query_mode="all")
    with pytest.raises(InputError, match="dimensions"):
        tap_metrics(queries, occluded[0], gt, occluded, gt)
    with pytest.raises(InputError, match="shapes disagree"):
        tap_metrics(queries, occluded, gt, occluded, gt[:, :, :3])


def test_evaluation_scales_pixels_to_256_before_thresholding():
    """A 6 px error on a 512 px wide input is 3 px at TAP-Vid's 256x256: within 4, not within 2."""
    t, n = 4, 3
    tracks = torch.rand(1, t, n, 2) * 500
    batch = {"representations": torch.zeros(1, t, 1, 512, 512), "tracks": tracks,
             "visibility": torch.ones(1, t, n),
             "queries": torch.cat([torch.zeros(1, n, 1), tracks[:, 0]], dim=-1)}
    pred = tracks + torch.tensor([6.0, 0.0])
    arrays = tapvid_arrays(batch, pred, torch.ones(1, t, n, dtype=torch.bool))
    assert np.allclose(arrays[0][0, :, 1:], tracks[0, 0].numpy()[:, ::-1] / 2)  # (t, y, x) at 256
    m = tap_metrics(*arrays)
    assert m["pts_within_2"][0] == 0.0 and m["pts_within_4"][0] == 1.0


def test_padded_tracks_are_not_scored():
    t = 4
    tracks = torch.rand(1, t, 3, 2) * 60
    batch = {"representations": torch.zeros(1, t, 1, 64, 64), "tracks": tracks,
             "visibility": torch.ones(1, t, 3), "queries": torch.cat([torch.zeros(1, 3, 1), tracks[:, 0]], -1),
             "track_mask": torch.tensor([[1.0, 1.0, 0.0]])}
    pred = tracks.clone()
    pred[:, :, 2] += 40.0  # the padded track is far off: it must not count
    arrays = tapvid_arrays(batch, pred, torch.ones(1, t, 3, dtype=torch.bool))
    assert arrays[2].shape == (1, 2, t, 2)
    assert tap_metrics(*arrays)["average_jaccard"][0] == 1.0
