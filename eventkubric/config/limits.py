"""Upper bounds of the size-like config keys, checked with the rest of the config before anything runs.

Without them a size past what a stage can hold is accepted and fails minutes into every attempt
(`render.width=100000`: Blender clamps the film to 65536 px and the passes no longer line up). Each bound
says where it comes from: Blender's own limits, the contract's integer types, or the memory one worker
holds (frames are streamed one at a time, so a frame's pixels, not the clip, set the render's memory).
"""

from __future__ import annotations

import math
from typing import Any

from eventkubric.config.loader import fail

# key -> (largest value, why); a [min, max] range is bounded by its max
LIMITS: dict[str, tuple[int, str]] = {
    "render.width": (8192, "8K; width x height is bounded too, by a worker's memory"),
    "render.height": (8192, "8K; width x height is bounded too, by a worker's memory"),
    "render.num_frames": (9600, "200 s at 48 fps: tracks hold num_tracks x num_frames in memory"),
    "render.samples": (16384, "Cycles' sample count beyond which the noise no longer falls visibly"),
    "render.adaptive_min_samples": (16384, "as render.samples"),
    "render.max_bounces": (1024, "Blender's limit for light path lengths"),
    "render.diffuse_bounces": (1024, "Blender's limit for light path lengths"),
    "render.glossy_bounces": (1024, "Blender's limit for light path lengths"),
    "render.transmission_bounces": (1024, "Blender's limit for light path lengths"),
    "render.transparent_bounces": (1024, "Blender's limit for light path lengths"),
    "scene.static_objects": (1000, "objects settle in one PyBullet world; segment ids are u2"),
    "scene.dynamic_objects": (1000, "objects settle in one PyBullet world; segment ids are u2"),
    "scene.spawn_tries": (100_000, "tries of one object's placement"),
    "scene.camera.clearance_tries": (100_000, "redraws of one camera path"),
    "upsample.max_subframes": (4096, "sub-frames of one frame interval, each a full frame in memory"),
    "upsample.batch_size": (256, "frames the interpolator holds at once"),
    "upsample.threads": (256, "torch threads of one interpolator"),
    "tracks.num_tracks": (65536, "query points of one sample"),
    "dataset.max_retries": (100, "attempts of one sample"),
}
# products of keys -> (largest value, why)
PRODUCT_LIMITS: dict[tuple[str, ...], tuple[int, str]] = {
    # measured: a gen worker's peak memory grows by 2.6 KB a pixel (128² to 512², exact interpolator)
    ("render.width", "render.height"): (2048 * 2048, "pixels a frame: about 2.6 KB each in one worker, "
                                                     "11 GB at this bound"),
    ("tracks.num_tracks", "render.num_frames"): (1 << 26, "track points of a sample, held in memory"),
}


def _value(cfg: Any, key: str) -> Any:
    for part in key.split("."):
        cfg = getattr(cfg, part)
    return cfg


def _largest(value: Any) -> float:
    return max(value) if isinstance(value, (tuple, list)) else value


def check_limits(cfg: Any) -> None:
    """Refuse, with one line naming the key and its limit, any size past its bound."""
    for key, (limit, why) in LIMITS.items():
        value = _value(cfg, key)
        if _largest(value) > limit:
            fail(key, f"must be <= {limit} ({why}), got {value}")
    for keys, (limit, why) in PRODUCT_LIMITS.items():
        values = [_largest(_value(cfg, key)) for key in keys]
        if math.prod(values) > limit:
            fail(keys[0], f"{' x '.join(keys)} must be <= {limit} ({why}), got {math.prod(values)}")
