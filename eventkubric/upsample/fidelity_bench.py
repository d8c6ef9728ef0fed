"""`eventkubric bench fidelity`: the events of upsampled keyframes against those of a dense render.

Each bench scene (preview preset; linear and panning camera; dynamic objects) is rendered twice: the
keyframes at 48 fps and the truth at 8x the rate over the same duration (motion is a function of time, so
keyframe k is dense frame 8k, bit for bit). Every interpolator/mode upsamples the keyframes as the pipeline
does and the event simulator (the sample's own thresholds) runs over that stream; it also runs over the
dense frames, whose events are the truth (`fidelity.event_fidelity`). Images are scored at t = j/8 against
dense frame 8k + j. Seconds per output frame are the upsampler's alone; `upsample_share_of_render` puts
the whole upsampling of an interval beside the rendering of one keyframe.
"""

from __future__ import annotations

import copy
import tempfile
import time
from pathlib import Path

import h5py
import hdf5plugin  # noqa: F401  (the sample file's Blosc filter)
import numpy as np

from eventkubric.config import Config, UpsampleConfig, load_config
from eventkubric.events import linear_to_log, sample_thresholds
from eventkubric.events.eventarray import empty_events
from eventkubric.events.stage import simulator_from_config
from eventkubric.seeding import stage_rng
from eventkubric.upsample.evaluate import log_luminance_mae, psnr_srgb
from eventkubric.upsample.fidelity import event_fidelity
from eventkubric.upsample.registry import make_interpolator
from eventkubric.upsample.stream import _pair, read_frame, read_timestamps, upsample_frames

DENSE_FACTOR = 8
# (name, seed, overrides): the camera motions of the paper, and a scene crowded with thrown objects
SCENES = (("linear", 0, ["scene.camera.linear_probability=1"]),
          ("panning", 0, ["scene.camera.linear_probability=0"]),
          ("dynamic", 1, ["scene.camera.linear_probability=1", "scene.dynamic_objects=[3, 3]"]))
# variant -> upsample keys; the one that matches UpsampleConfig's defaults is reported as "default"
VARIANTS = {"rife_midpoint": {"interpolator": "rife", "rife_mode": "midpoint"},
            "exact": {"interpolator": "exact"},
            "rife_per_frame": {"interpolator": "rife", "rife_mode": "per_frame"},
            "flow": {"interpolator": "flow"},
            "linear": {"interpolator": "linear"}}


def render_clip(cfg: Config, path: Path, seed: int, fps: float, num_frames: int) -> float:
    """Render scene `seed` at `fps`; returns seconds per rendered frame."""
    from eventkubric.render import render_sample
    from eventkubric.scene import sample_scene, simulate

    cfg = copy.deepcopy(cfg)
    cfg.render.fps, cfg.render.num_frames = fps, num_frames
    spec = sample_scene(cfg, seed, 0)
    with h5py.File(path, "w") as h5file:
        return render_sample(spec, simulate(spec, cfg), cfg, h5file)["seconds_per_frame"]


def _events(stream, cfg: Config, seed: int) -> tuple[np.ndarray, float, int]:
    """Events of a (t_us, radiance) stream with the sample's thresholds; seconds spent in the stream."""
    rng = stage_rng(seed, 0, "events")
    simulator = simulator_from_config(cfg.events, *sample_thresholds(rng, cfg.events), rng)
    chunks, seconds, frames = [empty_events()], 0.0, 0
    iterator = iter(stream)
    while True:
        start = time.perf_counter()
        item = next(iterator, None)
        seconds += time.perf_counter() - start
        if item is None:
            return np.concatenate(chunks), seconds, frames
        chunks.append(simulator.feed(item[0], linear_to_log(item[1], cfg.events.log_eps)))
        frames += 1


def _image_scores(frames: h5py.Group, dense: h5py.Group, cfg: Config) -> dict[str, list[float]]:
    """PSNR and log-luminance MAE of the interpolated frame at t = j/8 against dense frame 8k + j."""
    interpolator = make_interpolator(cfg.upsample.interpolator, cfg.upsample)
    keys, dense_times = read_timestamps(frames), read_timestamps(dense)
    psnr, mae = np.zeros(DENSE_FACTOR - 1), np.zeros(DENSE_FACTOR - 1)
    for k in range(len(keys) - 1):
        pair = _pair(*(read_frame(frames, i, interpolator.needs_depth) for i in (k, k + 1)))
        rows = DENSE_FACTOR * k + np.arange(1, DENSE_FACTOR)
        fractions = (dense_times[rows] - keys[k]) / (keys[k + 1] - keys[k])
        for j, (estimate, row) in enumerate(zip(interpolator(pair, fractions.tolist()), rows)):
            truth = np.asarray(dense["radiance"][row], np.float32)
            psnr[j] += psnr_srgb(estimate, truth) / (len(keys) - 1)
            mae[j] += log_luminance_mae(estimate, truth) / (len(keys) - 1)
    return {"psnr_db_per_t": psnr.round(2).tolist(), "log_luminance_mae_per_t": mae.round(4).tolist()}


def score_variant(frames: h5py.Group, dense: h5py.Group, truth: np.ndarray, cfg: Config, seed: int) -> dict:
    images = _image_scores(frames, dense, cfg)  # also loads the network before the stream is timed
    events, seconds, count = _events(upsample_frames(frames, cfg), cfg, seed)
    keys = read_timestamps(frames)
    height, width = frames["radiance"].shape[1:3]
    interpolated = count - len(keys)
    result = event_fidelity(events, truth, keys, height, width)
    result.update(images)
    result["interpolated_frames"] = interpolated
    result["seconds_per_output_frame"] = seconds / max(interpolated, 1)
    result["upsample_seconds_per_interval"] = seconds / (len(keys) - 1)
    return result


def _round(value):
    if isinstance(value, float):
        return round(value, 4)
    if isinstance(value, dict):
        return {k: _round(v) for k, v in value.items()}
    return value


def default_variant(variants: dict[str, dict]) -> str | None:
    """The variant the pipeline runs with its default upsample settings, if it is among `variants`."""
    defaults = UpsampleConfig()
    return next((name for name, keys in variants.items()
                 if all(getattr(defaults, key) == value for key, value in keys.items())), None)


def run_fidelity(size: int, keyframes: int, scenes=SCENES, variants=VARIANTS, samples: int = 16) -> dict:
    result: dict = {"size": size, "keyframes": keyframes, "dense_factor": DENSE_FACTOR, "samples": samples,
                    "default": default_variant(variants), "scenes": {}}
    with tempfile.TemporaryDirectory(prefix="eventkubric_bench_fidelity_") as tmp:
        for name, seed, overrides in scenes:
            scene_cfg = load_config("preview", overrides=[f"render.width={size}", f"render.height={size}",
                                                          f"render.samples={samples}", *overrides])
            key_path, dense_path = Path(tmp) / f"{name}_keys.h5", Path(tmp) / f"{name}_dense.h5"
            fps = scene_cfg.render.fps
            render_s = render_clip(scene_cfg, key_path, seed, fps, keyframes)
            render_clip(scene_cfg, dense_path, seed, DENSE_FACTOR * fps, DENSE_FACTOR * (keyframes - 1) + 1)
            with h5py.File(key_path) as keys, h5py.File(dense_path) as dense:
                frames, dense_frames = keys["frames"], dense["frames"]
                truth, _, _ = _events(((int(t), np.asarray(dense_frames["radiance"][i], np.float32))
                                       for i, t in enumerate(read_timestamps(dense_frames))), scene_cfg, seed)
                scene = {"render_seconds_per_keyframe": render_s, "variants": {}}
                for variant, keys_to_set in variants.items():
                    run_cfg = copy.deepcopy(scene_cfg)
                    for key, value in keys_to_set.items():
                        setattr(run_cfg.upsample, key, value)
                    scores = score_variant(frames, dense_frames, truth, run_cfg, seed)
                    scores["upsample_share_of_render"] = scores["upsample_seconds_per_interval"] / render_s
                    scene["variants"][variant] = scores
                result["scenes"][name] = scene
    return _round(result)


def run_benchmark(quick: bool = False) -> dict:
    if quick:
        return run_fidelity(size=32, keyframes=3, scenes=SCENES[:1], samples=4)
    return run_fidelity(size=64, keyframes=6)
