"""The references of `bench learning`: Lucas-Kanade on rendered frames, checked against an analytic
moving texture and against the rendered-geometry tracks of a generated sample, and on event stacks."""

import shutil

import h5py
import numpy as np
import pytest

from eventkubric.contract.schema import RGB
from eventkubric.errors import ConfigError, SampleError
from eventkubric.loader import EventKubricDataset
from eventkubric.tracker.evaluate import evaluate
from eventkubric.bench.image_reference import (event_images, event_reference, image_reference, lucas_kanade_tracks,
                                               pyramid_levels)
from eventkubric.tracker.model import EtapStyleTracker

OPTIONS = {"num_steps": 5, "num_events": 20_000, "traj_per_sample": 32}  # as test_generated_sample


def sliding_texture(steps: int, size: int, velocity: tuple[float, float]) -> np.ndarray:
    """[T, size, size] uint8: a sum of plane waves that moves by `velocity` px per step, computed exactly."""
    rng = np.random.default_rng(3)
    ys, xs = np.mgrid[0:size, 0:size].astype(np.float64)
    waves = [(rng.uniform(0.15, 0.6) * np.array([np.cos(a), np.sin(a)]), rng.uniform(0, 2 * np.pi))
             for a in rng.uniform(0, np.pi, 12)]
    frames = []
    for t in range(steps):
        x, y = xs - velocity[0] * t, ys - velocity[1] * t
        image = sum(np.sin(k[0] * x + k[1] * y + phase) for k, phase in waves)
        frames.append(np.clip(128 + 20 * image, 0, 255).round().astype(np.uint8))
    return np.stack(frames)


def test_lucas_kanade_recovers_a_known_subpixel_motion():
    velocity = np.array([0.7, -0.45])
    gray = sliding_texture(8, 64, tuple(velocity))
    queries = np.array([[0, 20.0, 30.0], [0, 40.5, 24.25], [3, 31.0, 33.0]], dtype=np.float32)
    tracks = lucas_kanade_tracks(gray, queries)
    steps = np.arange(8)[:, None]
    for n, (t0, x, y) in enumerate(queries):
        truth = np.array([x, y]) + np.clip(steps - t0, 0, None) * velocity
        assert np.abs(tracks[:, n] - truth).max() < 0.1  # measured 0.03 px
    assert np.all(tracks[:4, 2] == queries[2, 1:])  # held at its query until its query step


def test_pyramid_keeps_the_coarsest_level_at_least_16_px():
    assert [pyramid_levels(s, s) for s in (8, 16, 32, 64, 512)] == [0, 0, 1, 2, 5]


def test_image_reference_follows_the_rendered_geometry_of_a_generated_sample(generated_root, tiny_config):
    """The tracks come from rendered depth and camera poses, the reference from the rendered pixels."""
    data = EventKubricDataset(generated_root, "test", **OPTIONS)
    reference = image_reference(data)
    result = evaluate(EtapStyleTracker(tiny_config.model), data, references={"lk": reference})
    assert result["lk"]["average_pts_within_thresh"] > result["zero_motion"]["average_pts_within_thresh"] + 0.1


def test_image_reference_refuses_moved_pixels_and_samples_without_rgb(generated_root, tmp_path):
    with pytest.raises(ConfigError, match="crop_size or flip_prob"):
        image_reference(EventKubricDataset(generated_root, "test", flip_prob=0.5, **OPTIONS))
    root = tmp_path / "ek"
    shutil.copytree(generated_root, root)
    sample = next((root / "samples").glob("*.h5"))
    with h5py.File(sample, "a") as h5:
        del h5[RGB.key]
    data = EventKubricDataset(root, "test", **OPTIONS)
    batch = {k: v[None] for k, v in data[0].items()}
    with pytest.raises(SampleError, match="has no frames/rgb"):
        image_reference(data)(batch)


def test_event_images_move_with_the_events_that_make_them():
    """Stacks whose channels hold a moving texture's brightness change (the events of the last 1, 1/2 and
    1/4 step, signed) give images that Lucas-Kanade follows at the texture's speed; later channels, which
    the event images leave out, are noise here."""
    velocity = np.array([0.6, 0.35])
    fine = sliding_texture(33, 64, tuple(velocity / 4)).astype(np.float32)  # four sub-steps per step
    steps = 8
    stacks = np.random.default_rng(0).normal(0, 50, (steps, 10, 64, 64)).astype(np.float32)
    for t in range(steps):
        now = 4 * t + 4
        for c, window in enumerate((4, 2, 1)):
            stacks[t, c] = fine[now] - fine[now - window]
    images = event_images(stacks)
    assert images.dtype == np.uint8 and images.shape == (steps, 64, 64)
    queries = np.array([[0, 24.0, 30.0], [0, 36.5, 28.25]], dtype=np.float32)
    tracks = lucas_kanade_tracks(images, queries)
    truth = queries[None, :, 1:] + np.arange(steps)[:, None, None] * velocity
    assert np.abs(tracks - truth).max() < 0.3


def test_event_reference_tracks_a_generated_sample_and_refuses_moved_pixels(generated_root, tiny_config):
    data = EventKubricDataset(generated_root, "test", **OPTIONS)
    batch = {k: (v[None] if hasattr(v, "shape") else v) for k, v in data[0].items()}
    tracks, visible = event_reference(data)(batch)
    assert tracks.shape == batch["tracks"].shape and bool(visible.all())
    assert not np.allclose(tracks.numpy(), batch["queries"][:, None, :, 1:].expand_as(tracks).numpy())  # it moves
    with pytest.raises(ConfigError, match="crop_size or flip_prob"):
        event_reference(EventKubricDataset(generated_root, "test", flip_prob=0.5, **OPTIONS))
