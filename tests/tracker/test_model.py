"""Model forward on the tiny config: shapes, gradients, sliding windows, queries at any step."""

import pytest
import torch

from eventkubric.errors import InputError
from eventkubric.tracker.config import ModelConfig, load_tracker_config
from eventkubric.tracker.losses import track_loss, visibility_loss
from eventkubric.tracker.model import EtapStyleTracker, count_parameters, window_starts
from eventkubric.tracker.objective import TrainingObjective


def _inputs(b=2, t=10, n=6, size=32, channels=10, seed=0):
    g = torch.Generator().manual_seed(seed)
    reps = torch.randn(b, t, channels, size, size, generator=g)
    queries = torch.cat([torch.randint(0, t, (b, n, 1), generator=g).float(),
                         torch.rand(b, n, 2, generator=g) * (size - 1)], dim=-1)
    return reps, queries


@pytest.fixture
def tiny_config():
    """The tiny preset with 8-step windows (its own are 12), so that 10-12 steps take several windows."""
    return load_tracker_config("train_tiny", ["model.window=8"])


def test_the_tiny_preset_tracks_each_point_on_a_straight_path_from_its_query():
    cfg = load_tracker_config("train_tiny")
    assert (cfg.model.window, cfg.model.trajectory_degree) == (12, 1)
    reps, queries = _inputs(b=1, t=12, n=6, seed=3)
    with torch.no_grad():
        tracks = EtapStyleTracker(cfg.model).eval()(reps, queries).tracks[0]  # [T, N, 2]
    for n, q in enumerate(queries[0, :, 0].round().long().tolist()):
        path = tracks[q:, n]
        assert torch.allclose(path[0], queries[0, n, 1:], atol=1e-4)
        if len(path) > 2:  # equal steps: the second differences vanish
            assert torch.allclose(path[2:] - 2 * path[1:-1] + path[:-2], torch.zeros_like(path[2:]), atol=1e-3)


def test_window_starts_cover_sequences_of_any_length():
    assert window_starts(8, 8, 4) == [0]
    assert window_starts(5, 8, 4) == [0]
    assert window_starts(10, 8, 4) == [0, 4]  # 10 is no multiple of the stride: the last window is padded
    assert window_starts(24, 8, 4) == [0, 4, 8, 12, 16]
    for t in range(1, 40):
        starts = window_starts(t, 8, 4)
        assert starts[-1] + 8 >= t and all(b - a == 4 for a, b in zip(starts, starts[1:]))


def test_forward_shapes_and_iterations(tiny_config):
    model = EtapStyleTracker(tiny_config.model)
    reps, queries = _inputs(t=10)
    out = model.train()(reps, queries)
    assert out.tracks.shape == (2, 10, 6, 2) and out.visibility_logits.shape == (2, 10, 6)
    assert [w.start for w in out.windows] == [0, 4]
    assert all(len(w.tracks) == 4 and w.tracks[0].shape == (2, 8, 6, 2) for w in out.windows)
    cells = 32 // tiny_config.model.feature_stride  # the features' stride (the tiny model's is 1)
    assert out.fmaps.shape == (2, 10, 16, cells, cells)
    with torch.no_grad():
        assert len(model.eval()(reps, queries).windows[0].tracks) == 6
    # the padded tail: steps 8, 9 come from the last window, steps 4..7 were overwritten by it too
    last = out.windows[-1]
    active = last.active[:, None, :, None]
    q = queries[:, None, :, 1:]
    t_idx = torch.arange(10)[None, 4:, None, None]
    expected = torch.where(active & (t_idx >= queries[:, None, :, :1].round()), last.tracks[-1][:, :6], q)
    assert torch.allclose(out.tracks[:, 4:], expected)


def test_gradients_reach_the_encoder_and_every_part(tiny_config):
    model = EtapStyleTracker(tiny_config.model).train()
    reps, queries = _inputs(t=10, seed=1)
    out = model(reps, queries)
    gt = queries[:, None, :, 1:] + torch.randn(2, 10, 6, 2)
    visibility = (torch.rand(2, 10, 6) > 0.3).float()
    loss = track_loss(out, gt, visibility, queries) + visibility_loss(out, visibility, queries)
    loss.backward()
    for name in ("encoder.stem.0.weight", "token_proj.weight", "transformer.point_layers.0.virtual",
                 "vis_head.weight", "desc_update.1.weight"):
        grad = dict(model.named_parameters())[name].grad
        assert grad is not None and torch.isfinite(grad).all() and grad.abs().sum() > 0, name


def test_a_late_query_does_not_affect_earlier_windows(tiny_config):
    """A track whose query lies in the last window stays at its query and is masked out before."""
    model = EtapStyleTracker(tiny_config.model).eval()
    reps, queries = _inputs(b=1, t=12, n=5, seed=2)
    queries[0, :4, 0] = 0
    queries[0, 4, 0] = 10  # only windows starting at 4 and 8 contain step 10... window 0 does not
    moved = queries.clone()
    moved[0, 4, 1:] += 7.0
    with torch.no_grad():
        a, b = model(reps, queries), model(reps, moved)
    assert not a.windows[0].active[0, 4] and a.windows[-1].active[0, 4]
    assert torch.allclose(a.windows[0].tracks[-1][0, :, :4], b.windows[0].tracks[-1][0, :, :4], atol=1e-6)
    assert torch.equal(a.tracks[0, :10, 4], queries[0, 4, 1:].expand(10, 2))
    assert not torch.allclose(a.tracks[0, 11, 4], b.tracks[0, 11, 4])


def test_paper_size_model_has_about_45M_parameters():
    cfg = load_tracker_config("train_etap")
    n = count_parameters(EtapStyleTracker(cfg.model))
    assert 40e6 < n < 50e6
    assert cfg.model.pyramid_levels * (2 * cfg.model.corr_radius + 1) ** 2 == 196


def test_wrong_input_shapes_are_rejected(tiny_config):
    model = EtapStyleTracker(tiny_config.model)
    reps, queries = _inputs(channels=3)
    with pytest.raises(InputError, match="in_channels"):
        model(reps, queries)
    with pytest.raises(InputError, match="queries"):
        model(_inputs()[0], queries[..., :2])


def test_model_config_rejects_impossible_sizes():
    from eventkubric.errors import ConfigError
    with pytest.raises(ConfigError, match="model.stride"):
        load_tracker_config("train_tiny", ["model.stride=13"])  # windows of 12 would leave steps out
    with pytest.raises(ConfigError, match="num_heads"):
        ModelConfig(hidden_dim=30, num_heads=4).check("model")


@pytest.mark.parametrize("stride", [1, 2, 4])
def test_every_feature_stride_trains_at_64_pixels(tiny_config, stride):
    """A step of the objective at 64x64 for each stride (the layer-norm form of the encoder's ChannelNorm
    crashed the process at strides 2 and 4), with the features on the grid the stride says."""
    cfg = load_tracker_config("train_tiny", [f"model.feature_stride={stride}", "loss.alignment_weight=0"])
    objective = TrainingObjective(EtapStyleTracker(cfg.model), cfg.loss)
    reps, queries = _inputs(b=1, t=8, n=8, size=64)
    tracks = queries[:, None, :, 1:] + torch.randn(1, 8, 8, 2, generator=torch.Generator().manual_seed(0)).cumsum(1)
    losses = objective({"representations": reps, "queries": queries, "tracks": tracks,
                        "visibility": torch.ones(1, 8, 8)}, False)
    losses["total"].backward()
    assert torch.isfinite(losses["total"]) and losses["matching"] > 0
    assert objective.tracker.encode(reps).shape[-2:] == (64 // stride, 64 // stride)


@pytest.mark.parametrize("peak", [True, False])
def test_without_the_peak_move_the_updates_move_points_by_the_learnt_delta_alone(tiny_config, peak):
    """`model.iteration_peak = false`: with the head's delta zeroed, more update iterations leave every
    point where the chained start put it; with the peak move (the default) each iteration moves it."""
    from dataclasses import replace

    torch.manual_seed(0)
    model = EtapStyleTracker(replace(tiny_config.model, iteration_peak=peak)).eval()
    torch.nn.init.zeros_(model.head.weight)
    reps, queries = _inputs()
    with torch.no_grad():
        one, three = (model(reps, queries, iterations=k).tracks for k in (1, 3))
    assert torch.equal(one, three) != peak, (one - three).abs().max()
