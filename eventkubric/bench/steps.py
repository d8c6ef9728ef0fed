"""`eventkubric bench steps`: how close `exact`'s events at each sub-frame step are to their own limit, at
the paper preset's size, and what each step costs beside the render.

`upsample.max_motion_px` (the paper's one pixel) decides how finely each keyframe interval is cut. The
stream's events converge as the step shrinks; at 64² (`bench fidelity`) the one-pixel stream holds about
96 % of its limit, because there every surface is a few pixels wide. This bench measures the preset's own
size, so that the preset's step is chosen on its own images (docs/upsample.md, "Is either side converged in
time?"). Per sample: scene and simulate of the whole clip, its first `FRAMES` frames rendered as gen renders
them (as `bench paper --frames` does: the camera moves as in the full clip), then the upsampled stream and
the event simulator at each step, with the sub-frame cap lifted so that no interval is capped. Events are
reported over those of the finest step.
"""

from __future__ import annotations

import copy
import tempfile
from pathlib import Path

import h5py
import hdf5plugin  # noqa: F401  (the sample file's Blosc filter)
import numpy as np

from eventkubric.bench.fidelity import stream_events
from eventkubric.bench.paper import simulate_first_frames
from eventkubric.config.loader import merge_into
from eventkubric.config.settings import Config, load_config
from eventkubric.generate.chain import Render, SampleKey, run_chain
from eventkubric.upsample.stream import REQUIRED, upsample_frames

PRESET = "eventkubric"
SAMPLES = (SampleKey(11, 1), SampleKey(11, 4))  # a panning and a linear paper sample (`bench motion`'s seed)
FRAMES = 6
STEPS_PX = (2.0, 1.0, 0.5, 0.25)  # the finest is the reference
UNCAPPED = 1024  # sub-frames per interval allowed here, far above what these steps need


def render_first_frames(cfg: Config, key: SampleKey, frames: int, path: Path) -> tuple[dict, float]:
    """The sample's first `frames` frames as arrays, and the render's seconds per frame."""
    simulated, clip = simulate_first_frames(cfg, key, frames)
    render = Render(h5py.File(path, "w"))
    try:
        group = run_chain([render], simulated, clip, key)
        arrays = {name: np.asarray(group[name][:]) for name in REQUIRED}
    finally:
        render.h5.close()
    return arrays, float(render.timings["seconds_per_frame"])


def events_per_step(frames: dict, cfg: Config, key: SampleKey, steps=STEPS_PX) -> dict[float, dict]:
    """Events, sub-frames and stream seconds of the default upsampler at each step."""
    result = {}
    for step in steps:
        run_cfg = copy.deepcopy(cfg)
        merge_into(run_cfg.upsample, {"max_motion_px": step, "max_subframes": UNCAPPED}, "upsample.")
        run_cfg.check()
        events, seconds, count = stream_events(upsample_frames(frames, run_cfg), run_cfg, key.seed)
        result[step] = {"events": int(len(events)), "output_frames": count, "stream_seconds": seconds}
    return result


def score_sample(cfg: Config, key: SampleKey, frames: int, steps=STEPS_PX) -> dict:
    with tempfile.TemporaryDirectory(prefix="eventkubric_bench_steps_") as tmp:
        arrays, render_s = render_first_frames(cfg, key, frames, Path(tmp) / "frames.h5")
    per_step = events_per_step(arrays, cfg, key, steps)
    finest = per_step[min(steps)]["events"]
    intervals = frames - 1
    motion = np.linalg.norm(arrays["forward_flow"][:-1], axis=-1).max(axis=(1, 2))
    return {"seed": key.seed, "index": key.index, "render_seconds_per_frame": render_s,
            "max_motion_px_per_interval": [round(float(m), 2) for m in motion],
            "steps": {str(step): {**scores, "events_over_finest": scores["events"] / max(finest, 1),
                                  "stream_share_of_render": scores["stream_seconds"] / intervals / render_s}
                      for step, scores in per_step.items()}}


def run_benchmark(quick: bool = False) -> dict:
    overrides = ["render.width=32", "render.height=32", "render.samples=4"] if quick else []
    cfg = load_config(PRESET, overrides=overrides)
    # quick: a 32² clip moves under a pixel per interval, so only the finest steps cut it
    samples, frames, steps = (SAMPLES[:1], 3, STEPS_PX[2:]) if quick else (SAMPLES, FRAMES, STEPS_PX)
    return {"preset": PRESET, "size": cfg.render.width, "samples_per_pixel": cfg.render.samples,
            "frames": frames, "default_step_px": cfg.upsample.max_motion_px,
            "samples": [score_sample(cfg, key, frames, steps) for key in samples]}
