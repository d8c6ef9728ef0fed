"""Moving textured blobs rendered as event-like stacks: loader-contract items with exactly known tracks.

Used by the tests and the benchmark so the tracker can be trained and checked without rendered samples.
A scene is an analytic intensity function I(p, tau): a textured background panning slowly, under discs
with their own textures moving on parabolic paths, nearer discs occluding farther ones. Channel c of the
stack at step t is the intensity change over the last 2^-c of a step, I(tau_t) - I(tau_t - 2^-c), i.e.
what an event camera integrates over nested windows. The time-inverted, rotated twin is rendered from the
same function at mirrored times and rotated pixels, so it is exact rather than approximated.
`RigidTextureDataset` renders a random texture under rigid motion instead: the tracker's analytic check.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch.utils.data import Dataset

from eventkubric.seeding import stage_rng


def rotate_points(xy: np.ndarray, k: int, width: int, height: int) -> np.ndarray:
    """Pixel positions under k quarter turns of the image as np.rot90 does (x' = y, y' = W - 1 - x)."""
    xy = np.asarray(xy, dtype=np.float64).copy()
    for _ in range(k % 4):
        xy = np.stack([xy[..., 1], width - 1 - xy[..., 0]], axis=-1)
        width, height = height, width
    return xy


@dataclass
class _Layer:
    """A texture sum of two plane waves; `centre(tau)` moves it, `radius` None is the whole background."""

    freq: np.ndarray  # [2, 2]
    phase: np.ndarray  # [2]
    start: np.ndarray  # [2]
    velocity: np.ndarray  # [2]
    accel: np.ndarray  # [2]
    radius: float | None

    def centre(self, tau: np.ndarray | float) -> np.ndarray:
        tau = np.asarray(tau, dtype=np.float64)[..., None]
        return self.start + self.velocity * tau + 0.5 * self.accel * tau ** 2

    def texture(self, local: np.ndarray) -> np.ndarray:
        a = np.sin(local @ self.freq[0] + self.phase[0])
        b = np.cos(local @ self.freq[1] + self.phase[1])
        return 0.5 + 0.25 * a + 0.2 * b


class BlobScene:
    """One sample's layers (background first, then discs far to near)."""

    def __init__(self, rng: np.random.Generator, width: int, height: int, num_blobs: int) -> None:
        self.width, self.height = width, height
        size = min(width, height)

        def layer(radius, speed, start):
            angle = rng.uniform(0, 2 * np.pi)
            return _Layer(freq=rng.uniform(0.25, 0.8, (2, 2)) * rng.choice([-1, 1], (2, 2)),
                          phase=rng.uniform(0, 2 * np.pi, 2), start=start,
                          velocity=speed * np.array([np.cos(angle), np.sin(angle)]),
                          accel=rng.uniform(-0.05, 0.05, 2), radius=radius)

        self.layers = [layer(None, rng.uniform(0.3, 0.8), np.zeros(2))]
        for _ in range(num_blobs):
            start = rng.uniform(0.25, 0.75, 2) * np.array([width, height])
            self.layers.append(layer(rng.uniform(0.12, 0.22) * size, rng.uniform(0.8, 2.0), start))

    def intensity(self, xy: np.ndarray, tau: float) -> np.ndarray:
        """I at pixel positions xy [..., 2] and time tau (in steps)."""
        background = self.layers[0]
        value = background.texture(xy - background.centre(tau))
        for blob in self.layers[1:]:
            local = xy - blob.centre(tau)
            alpha = np.clip(blob.radius - np.linalg.norm(local, axis=-1) + 0.5, 0.0, 1.0)
            value = (1 - alpha) * value + alpha * blob.texture(local)
        return value

    def covered(self, xy: np.ndarray, tau: np.ndarray, above: int) -> np.ndarray:
        """[T, N] whether a disc nearer than layer `above` covers the points (its soft edge included)."""
        hidden = np.zeros(xy.shape[:-1], dtype=bool)
        for blob in self.layers[above + 1:]:
            hidden |= np.linalg.norm(xy - blob.centre(tau)[:, None], axis=-1) < blob.radius + 0.5
        return hidden

    def tracks(self, rng: np.random.Generator, num_tracks: int, num_steps: int):
        """[T, N, 2] positions and [T, N] visibility; half the points on discs, half on the background."""
        tau = np.arange(num_steps, dtype=np.float64)
        points, visible = [], []
        while sum(p.shape[1] for p in points) < num_tracks:
            index = int(rng.integers(0, len(self.layers))) if rng.random() < 0.5 else 0
            layer = self.layers[index]
            if layer.radius is None:
                offset = rng.uniform(0, 1, 2) * np.array([self.width - 1, self.height - 1])
            else:
                r, a = 0.8 * layer.radius * np.sqrt(rng.random()), rng.uniform(0, 2 * np.pi)
                offset = np.array([r * np.cos(a), r * np.sin(a)])
            xy = (layer.centre(tau) + offset)[:, None]  # [T, 1, 2]
            inside = ((xy >= 0) & (xy <= np.array([self.width - 1, self.height - 1]))).all(-1)
            vis = inside & ~self.covered(xy, tau, index)
            if vis.any():
                points.append(xy)
                visible.append(vis)
        return np.concatenate(points, axis=1)[:, :num_tracks], np.concatenate(visible, axis=1)[:, :num_tracks]


class RigidTextureScene:
    """A band-limited random texture under one rigid motion (rotation about a centre plus translation).

    The texture sums plane waves of random directions and wavelengths of 7-30 px, so it is distinct
    everywhere (unlike `BlobScene`'s two-wave textures, which repeat within a few cells) and a point's
    neighbourhood identifies it. Speeds span sub-pixel to several pixels per step and rotations up to
    3 degrees per step: the motions the tracker's test asks it to follow. Every point stays visible while
    it is inside the image.
    """

    waves = 24

    def __init__(self, rng: np.random.Generator, width: int, height: int, _: int = 0) -> None:
        self.width, self.height = width, height
        angle = rng.uniform(0, 2 * np.pi, self.waves)
        magnitude = rng.uniform(0.2, 0.9, self.waves)  # rad/px
        self.freq = magnitude[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=-1)  # [K, 2]
        self.phase = rng.uniform(0, 2 * np.pi, self.waves)
        self.amplitude = rng.uniform(0.5, 1.0, self.waves) * 0.3 / np.sqrt(self.waves)
        heading = rng.uniform(0, 2 * np.pi)
        self.velocity = rng.uniform(0.2, 3.0) * np.array([np.cos(heading), np.sin(heading)])  # px/step
        self.spin = np.deg2rad(rng.uniform(-3.0, 3.0))  # rad/step
        self.centre = rng.uniform(0.3, 0.7, 2) * np.array([width, height])

    def _rotate(self, xy: np.ndarray, angle: np.ndarray | float) -> np.ndarray:
        c, s = np.cos(angle), np.sin(angle)
        d = xy - self.centre
        return self.centre + np.stack([c * d[..., 0] - s * d[..., 1], s * d[..., 0] + c * d[..., 1]], axis=-1)

    def position(self, points: np.ndarray, tau: np.ndarray | float) -> np.ndarray:
        """Where the texture point at `points` (its place at tau = 0) is at time tau (in steps)."""
        tau = np.asarray(tau, dtype=np.float64)[..., None]
        return self._rotate(points, self.spin * tau[..., 0]) + self.velocity * tau

    def intensity(self, xy: np.ndarray, tau: float) -> np.ndarray:
        """I at pixel positions xy [..., 2] and time tau: the texture at the point now there."""
        source = self._rotate(xy - self.velocity * tau, -self.spin * tau)
        return 0.5 + (self.amplitude * np.sin(source @ self.freq.T + self.phase)).sum(-1)

    def tracks(self, rng: np.random.Generator, num_tracks: int, num_steps: int):
        """[T, N, 2] positions and [T, N] visibility (inside the image) of points visible at step 0."""
        start = rng.uniform(0, 1, (num_tracks, 2)) * np.array([self.width - 1, self.height - 1])
        xy = self.position(start[None], np.arange(num_steps, dtype=np.float64)[:, None])
        visible = ((xy >= 0) & (xy <= np.array([self.width - 1, self.height - 1]))).all(-1)
        return xy, visible


def render_stack(scene: BlobScene | RigidTextureScene, num_steps: int, channels: int, k: int = 0, inverted: bool = False,
                 scale: float = 1.0) -> np.ndarray:
    """[T, C, H', W'] stacks of the scene, or of its time-inverted twin rotated by k quarter turns."""
    w, h = (scene.width, scene.height) if k % 2 == 0 else (scene.height, scene.width)
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    source = rotate_points(np.stack([xs, ys], axis=-1), -k % 4, w, h)  # twin pixel -> sample pixel
    last = num_steps - 1
    out = np.empty((num_steps, channels, h, w), dtype=np.float32)
    for t in range(num_steps):
        # the twin's step t sees the sample's time running backwards from last - t
        now = last - t if inverted else t
        direction = 1.0 if inverted else -1.0
        current = scene.intensity(source, now)
        for c in range(channels):
            window = 2.0 ** -c  # divided out so every channel reads as a rate of change
            out[t, c] = scale * (current - scene.intensity(source, now + direction * window)) / window
    return out


class MovingBlobsDataset(Dataset):
    """Items as `eventkubric.loader.EventKubricDataset` gives them: `representations` [T, C, H, W], `tracks`
    [T, N, 2], `visibility` [T, N], `queries` [N, 3] as (t, x, y), `track_mask` [N]; with `twins=True` also
    the same keys prefixed `twin_` for the time-inverted sample rotated by a random multiple of 90 degrees
    (`twin_rotation` fixes it), `twin_time_index` [T] (the item step of each twin step) and `twin_rotation`
    (counter-clockwise quarter turns). Track k of the twin is track k of the item."""

    scene_type = BlobScene  # built as scene_type(rng, width, height, num_blobs)

    def __init__(self, num_samples: int = 1, num_steps: int = 12, height: int = 32, width: int = 32,
                 num_tracks: int = 16, channels: int = 10, num_blobs: int = 3, seed: int = 0,
                 twins: bool = False, twin_rotation: int | None = None, query_steps: str = "first") -> None:
        if query_steps not in ("first", "random"):
            raise ValueError("query_steps must be 'first' or 'random'")
        self.num_samples, self.num_steps = num_samples, num_steps
        self.height, self.width, self.num_tracks = height, width, num_tracks
        self.channels, self.num_blobs, self.seed = channels, num_blobs, seed
        self.twins, self.twin_rotation, self.query_steps = twins, twin_rotation, query_steps
        self._cache: dict[int, dict] = {}  # items are pure functions of (seed, index): render once

    def __len__(self) -> int:
        return self.num_samples

    def __getitem__(self, index: int) -> dict:
        if index not in self._cache:
            self._cache[index] = self._render(index)
        return self._cache[index]

    def scene(self, index: int) -> tuple[BlobScene | RigidTextureScene, np.ndarray, np.ndarray, np.random.Generator]:
        """The scene of item `index` with its tracks [T, N, 2] and visibility [T, N]."""
        rng = stage_rng(self.seed, index, "tracker-synthetic")
        scene = self.scene_type(rng, self.width, self.height, self.num_blobs)
        tracks, visible = scene.tracks(rng, self.num_tracks, self.num_steps)
        return scene, tracks, visible, rng

    def _render(self, index: int) -> dict:
        scene, tracks, visible, rng = self.scene(index)
        steps = [np.flatnonzero(v) for v in visible.T]
        q_t = np.array([s[0] if self.query_steps == "first" else rng.choice(s) for s in steps])
        n = np.arange(self.num_tracks)
        item = _item(render_stack(scene, self.num_steps, self.channels), tracks, visible,
                     np.concatenate([q_t[:, None], tracks[q_t, n]], axis=1))
        if self.twins:
            k = int(rng.integers(0, 4)) if self.twin_rotation is None else self.twin_rotation
            last = self.num_steps - 1
            twin_tracks = rotate_points(tracks[::-1], k, self.width, self.height)
            twin_q = np.concatenate([last - q_t[:, None], twin_tracks[last - q_t, n]], axis=1)
            twin = _item(render_stack(scene, self.num_steps, self.channels, k, inverted=True),
                         twin_tracks, visible[::-1], twin_q)
            item.update({f"twin_{key}": value for key, value in twin.items()})
            item["twin_time_index"] = torch.arange(last, -1, -1)
            item["twin_rotation"] = torch.tensor(k)
        return item


def _item(representations, tracks, visible, queries) -> dict:
    return {"representations": torch.from_numpy(np.ascontiguousarray(representations, dtype=np.float32)),
            "tracks": torch.from_numpy(np.ascontiguousarray(tracks, dtype=np.float32)),
            "visibility": torch.from_numpy(np.ascontiguousarray(visible, dtype=np.float32)),
            "queries": torch.from_numpy(np.ascontiguousarray(queries, dtype=np.float32)),
            "track_mask": torch.ones(tracks.shape[1], dtype=torch.float32)}


class RigidTextureDataset(MovingBlobsDataset):
    """`MovingBlobsDataset` items of `RigidTextureScene`s: the analytic matching check's data."""

    scene_type = RigidTextureScene
