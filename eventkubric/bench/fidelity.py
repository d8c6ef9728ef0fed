"""`eventkubric bench fidelity`: the events of upsampled keyframes against those of a dense render.

Each bench scene (preview preset; linear and panning camera; dynamic objects) is rendered at `factor` x the
keyframe rate over the same duration: the truth, with `factor` (>= 8, a power of two) chosen from the
keyframes' rendered flow so that nothing moves more than a pixel between dense frames (`dense_factor`).
Motion is a function of time, so keyframe k is dense frame factor*k bit for bit; only the keyframes'
flows and depth need a render of their own, a 1-sample data render at 48 fps (`keyframes_from_dense`).
Every interpolator/mode upsamples the keyframes as the pipeline does and the event simulator (the
sample's own thresholds) runs over that stream; it also runs over the dense frames, whose events are the
truth (`fidelity.event_fidelity`). The dense render carries its own sampling noise, which changes
wherever the image moves and which no interpolation can reproduce: a second dense render with another
sampling seed, scored like a variant, is the `noise_floor`. Images are scored at t = j/factor against
dense frame factor*k + j. Seconds per output frame are the upsampler's alone; `upsample_share_of_render`
puts the whole upsampling of an interval beside the rendering of one frame. The truth and its keyframes
are rendered at `BENCH_SIZE` with `BENCH_SAMPLES`, 16x the preset's 16, so that the bench scores the
motion and not the render noise (docs/upsample.md, "Event fidelity").
"""

from __future__ import annotations

import copy
import math
import tempfile
from pathlib import Path
from typing import Mapping

import h5py
import hdf5plugin  # noqa: F401  (the sample file's Blosc filter)
import numpy as np

from eventkubric.bench.events_in_memory import EventsInMemory
from eventkubric.bench.fidelity_cases import SCENES, VARIANTS
from eventkubric.bench.fidelity_metrics import event_fidelity
from eventkubric.bench.interpolator_scores import log_luminance_mae, psnr_srgb
from eventkubric.config.loader import merge_into
from eventkubric.config.settings import Config, UpsampleConfig, load_config
from eventkubric.errors import InputError
from eventkubric.generate.chain import SampleKey, run_chain, scene_to_render
from eventkubric.upsample.registry import make_interpolator
from eventkubric.upsample.stream import frame_pair, read_frame, read_timestamps, upsample_frames

MIN_DENSE_FACTOR = 8  # dense frames per keyframe interval at least; more where the keyframes move more
RESEEDED_CYCLES_SEED = 2**31 - 2  # any seed but the scene's: the noise-floor render's other noise
# Size and samples of the dense truth (and so of the keyframes, among its frames): at few samples the
# denoised render's noise, which changes wherever the image moves, makes events no interpolation should
# reproduce; why 64² at 256 spp is in docs/upsample.md, "Event fidelity".
BENCH_SIZE, BENCH_SAMPLES = 64, 256
MIN_SIZE = 16  # smallest --size


def render_clip(cfg: Config, path: Path, seed: int, fps: float, num_frames: int, **options) -> float:
    """Scene `seed` through stages 1-3 at `fps` (`options` go to the render stage); returns seconds per
    rendered frame."""
    cfg = copy.deepcopy(cfg)
    cfg.render.fps, cfg.render.num_frames = fps, num_frames
    key = SampleKey(seed, 0)
    with h5py.File(path, "w") as h5file:
        stages = scene_to_render(h5file, **options)
        run_chain(stages, key, cfg, key)
        return stages[-1].timings["seconds_per_frame"]


def dense_factor(keys: h5py.Group) -> int:
    """Dense frames per keyframe interval: a power of two >= MIN_DENSE_FACTOR such that nothing moves more
    than a pixel between dense frames (the pipeline's own criterion). A coarser truth misses the texture
    its pixels cross between two of its frames (docs/upsample.md)."""
    motion = float(np.linalg.norm(np.asarray(keys["forward_flow"][:-1]), axis=-1).max())
    return max(MIN_DENSE_FACTOR, 1 << max(0, math.ceil(math.log2(max(motion, 1.0)))))


def _factor(dense: h5py.Group, num_keys: int) -> int:
    return (len(dense["timestamps"]) - 1) // (num_keys - 1)


def keyframes_from_dense(dense: h5py.Group, keys: h5py.Group) -> dict[str, np.ndarray]:
    """The keyframes: images of every `factor`th dense frame, flows and depth of the data-only keyframe render.

    Motion is a function of time and the sampling seed is fixed, so keyframe k's beauty render IS dense
    frame factor*k, bit for bit (tested); rendering it again would only cost time. Its flows are not: they
    point to the next keyframe, not to the next dense frame, hence the cheap 1-sample data render at 48 fps.
    """
    frames = {name: np.asarray(keys[name][:]) for name in ("timestamps", "forward_flow", "backward_flow",
                                                          "depth")}
    factor = _factor(dense, len(frames["timestamps"]))
    frames["radiance"] = np.asarray(dense["radiance"][::factor])
    if not np.array_equal(np.asarray(dense["timestamps"][::factor]), frames["timestamps"]):
        raise AssertionError("a dense frame is not at its keyframe's time: the motion depends on the frame rate")
    return frames


def stream_events(stream, cfg: Config, seed: int) -> tuple[np.ndarray, float, int]:
    """Events of a (t_us, radiance) stream with the sample's thresholds; seconds spent in the stream."""
    return run_chain([EventsInMemory()], stream, cfg, SampleKey(seed, 0))


def _dense_rows(k: int, factor: int) -> np.ndarray:
    """Dense frames strictly inside keyframe interval k: t = j/factor, j = 1..factor-1."""
    return factor * k + np.arange(1, factor)


def _image_scores(estimates, dense: h5py.Group, intervals: int) -> dict[str, list[float]]:
    """PSNR and log-luminance MAE per t = j/factor of `estimates` (per interval k: its factor-1 frames)
    against the dense frames factor*k + j, averaged over the intervals."""
    factor = _factor(dense, intervals + 1)
    psnr, mae = np.zeros(factor - 1), np.zeros(factor - 1)
    for k, images in enumerate(estimates):
        for j, (estimate, row) in enumerate(zip(images, _dense_rows(k, factor))):
            truth = np.asarray(dense["radiance"][row], np.float32)
            psnr[j] += psnr_srgb(estimate, truth) / intervals
            mae[j] += log_luminance_mae(estimate, truth) / intervals
    return {"psnr_db_per_t": psnr.round(2).tolist(), "log_luminance_mae_per_t": mae.round(4).tolist()}


def _interpolated(frames: Mapping[str, np.ndarray], dense: h5py.Group, cfg: Config):
    """Per keyframe interval, the interpolator's frames at the dense frames' times inside it."""
    interpolator = make_interpolator(cfg.upsample.interpolator, cfg.upsample)
    keys, dense_times = read_timestamps(frames), read_timestamps(dense)
    factor = _factor(dense, len(keys))
    for k in range(len(keys) - 1):
        pair = frame_pair(*(read_frame(frames, i, interpolator.needs_depth) for i in (k, k + 1)))
        fractions = (dense_times[_dense_rows(k, factor)] - keys[k]) / (keys[k + 1] - keys[k])
        yield interpolator(pair, fractions.tolist())


def _radiance_stream(frames: h5py.Group, step: int = 1):
    """Every `step`th frame as (t_us, radiance); keyframes are kept for any step that divides the factor."""
    times = read_timestamps(frames)
    return ((int(times[i]), np.asarray(frames["radiance"][i], np.float32)) for i in range(0, len(times), step))


def score_variant(frames: Mapping[str, np.ndarray], dense: h5py.Group, truth: np.ndarray, cfg: Config,
                  seed: int) -> dict:
    keys = read_timestamps(frames)
    images = _image_scores(_interpolated(frames, dense, cfg), dense, len(keys) - 1)  # loads the network
    events, seconds, count = stream_events(upsample_frames(frames, cfg), cfg, seed)
    height, width = frames["radiance"].shape[1:3]
    interpolated = count - len(keys)
    result = event_fidelity(events, truth, keys, height, width)
    result.update(images)
    result["interpolated_frames"] = interpolated
    result["seconds_per_output_frame"] = seconds / max(interpolated, 1)
    result["upsample_seconds_per_interval"] = seconds / (len(keys) - 1)
    return result


def score_noise_floor(reseeded: h5py.Group, dense: h5py.Group, truth: np.ndarray, cfg: Config, seed: int,
                      key_times: np.ndarray) -> dict:
    """The same scores for the dense render with another sampling seed: render noise alone, no
    interpolation. No interpolator can reproduce the truth's own noise, so this is about what is reachable."""
    events, _, _ = stream_events(_radiance_stream(reseeded), cfg, seed)
    height, width = dense["radiance"].shape[1:3]
    result = event_fidelity(events, truth, key_times, height, width)
    factor = _factor(dense, len(key_times))
    images = ([np.asarray(reseeded["radiance"][row], np.float32) for row in _dense_rows(k, factor)]
              for k in range(len(key_times) - 1))
    result.update(_image_scores(images, dense, len(key_times) - 1))
    return result


def score_half_rate(dense: h5py.Group, truth: np.ndarray, cfg: Config, seed: int, key_times: np.ndarray) -> dict:
    """The truth's own events at half its frame rate (every other dense frame) scored against it: how far
    the truth is from converged in time. Its count rises with the rate, partly because each frame brings
    new render noise (docs/upsample.md, "Is either side converged in time?")."""
    events, _, _ = stream_events(_radiance_stream(dense, step=2), cfg, seed)
    height, width = dense["radiance"].shape[1:3]
    return event_fidelity(events, truth, key_times, height, width)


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


def _scene_config(size: int, samples: int, overrides: list[str]) -> Config:
    return load_config("preview", overrides=[f"render.width={size}", f"render.height={size}",
                                             f"render.samples={samples}", *overrides])


def run_scene(cfg: Config, seed: int, keyframes: int, variants: dict[str, dict], tmp: Path) -> dict:
    """Render one bench scene (data-only keyframes, dense truth, reseeded dense) and score every variant."""
    tmp.mkdir(exist_ok=True)
    paths = {name: tmp / f"{name}.h5" for name in ("dense", "reseeded", "keys")}
    render_clip(cfg, paths["keys"], seed, cfg.render.fps, keyframes, passes="annotations")
    with h5py.File(paths["keys"]) as keys:
        factor = dense_factor(keys["frames"])
    fps, dense_count = factor * cfg.render.fps, factor * (keyframes - 1) + 1
    render_s = render_clip(cfg, paths["dense"], seed, fps, dense_count)
    render_clip(cfg, paths["reseeded"], seed, fps, dense_count, passes="beauty",
                cycles_seed=RESEEDED_CYCLES_SEED)
    with h5py.File(paths["dense"]) as dense, h5py.File(paths["reseeded"]) as reseeded, \
            h5py.File(paths["keys"]) as keys:
        dense_frames = dense["frames"]
        frames = keyframes_from_dense(dense_frames, keys["frames"])
        truth, _, _ = stream_events(_radiance_stream(dense_frames), cfg, seed)
        scene = {"dense_factor": factor, "render_seconds_per_keyframe": render_s,
                 "noise_floor": score_noise_floor(reseeded["frames"], dense_frames, truth, cfg, seed,
                                                  frames["timestamps"]),
                 "dense_half_rate": score_half_rate(dense_frames, truth, cfg, seed, frames["timestamps"]),
                 "variants": {}}
        for variant, keys_to_set in variants.items():
            run_cfg = copy.deepcopy(cfg)
            merge_into(run_cfg.upsample, keys_to_set, "upsample.")  # type-checked like --set
            run_cfg.check()
            scores = score_variant(frames, dense_frames, truth, run_cfg, seed)
            scores["upsample_share_of_render"] = scores["upsample_seconds_per_interval"] / render_s
            scene["variants"][variant] = scores
    return scene


def run_fidelity(size: int, keyframes: int, scenes=SCENES, variants=VARIANTS,
                 samples: int = BENCH_SAMPLES) -> dict:
    result: dict = {"size": size, "keyframes": keyframes, "min_dense_factor": MIN_DENSE_FACTOR, "samples": samples,
                    "default": default_variant(variants), "scenes": {}}
    with tempfile.TemporaryDirectory(prefix="eventkubric_bench_fidelity_") as tmp:
        for name, seed, overrides in scenes:
            result["scenes"][name] = run_scene(_scene_config(size, samples, overrides), seed, keyframes,
                                               variants, Path(tmp) / name)
    return _round(result)


def samples_at(size: int) -> int:
    """Samples per pixel at `size` that keep the bench's pixel-samples per frame, so the render's noise per
    pixel stays about that of BENCH_SIZE at BENCH_SAMPLES (docs/upsample.md, "Event fidelity")."""
    return max(1, round(BENCH_SAMPLES * (BENCH_SIZE / size) ** 2))


def run_benchmark(quick: bool = False, size: int | None = None, scenes: list[str] | None = None,
                  variants: list[str] | None = None) -> dict:
    """The default run, or at another `size` (samples from `samples_at`) and on named scenes and variants."""
    if quick:
        return run_fidelity(size=32, keyframes=3, scenes=SCENES[:1], samples=4)
    size = BENCH_SIZE if size is None else size
    if size < MIN_SIZE:
        raise InputError(f"--size {size} is too small to score; use at least {MIN_SIZE}")
    chosen_scenes = tuple(s for s in SCENES if scenes is None or s[0] in scenes)
    chosen_variants = {k: v for k, v in VARIANTS.items() if variants is None or k in variants}
    return run_fidelity(size=size, keyframes=6, scenes=chosen_scenes, variants=chosen_variants,
                        samples=samples_at(size))
