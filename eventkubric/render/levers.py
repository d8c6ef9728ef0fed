"""Render cost levers: each one's speed-up on the paper preset and its cost in image and event fidelity.

Every variant renders the same scene (paper preset, one seed, a few frames at a reduced size) and is
scored against a 256-sample render of the same frames with otherwise baseline settings:
- speed: steady-state process CPU seconds per frame (frames after the first, whose render also syncs the
  scene into Cycles), which a shared, busy machine inflates far less than wall time;
- image: PSNR of the sRGB frames;
- events: the clip is upsampled and run through ESIM as the pipeline does, and the events are compared
  with those of the reference clip by `upsample.fidelity.event_fidelity` (count ratio, pixel maps).
The baseline is rendered first and last (A..A) and its best time kept.
Levers that are not configuration keys (world map, BVH, shader nodes) are applied to the built scene
by a `tweak` here, for measurement only.
"""

from __future__ import annotations

import contextlib
import dataclasses
import tempfile
from collections.abc import Callable
from pathlib import Path
from unittest import mock

import h5py
import numpy as np

from eventkubric.config import Config, load_config

REFERENCE_SAMPLES = 256
TARGETS = {"psnr_db": 40.0, "count_ratio": (0.97, 1.03), "pixel_correlation": 0.99}


@dataclasses.dataclass(frozen=True)
class Lever:
    """One variant: `--set` overrides on the preset and/or a change to the built Blender scene."""

    name: str
    overrides: tuple[str, ...] = ()
    tweak: Callable | None = None
    annotations: bool = True


def _world_map(resolution: int) -> Callable:
    def tweak(scene) -> None:
        scene.world.cycles.sample_map_resolution = resolution
    return tweak


def _spatial_splits(scene) -> None:
    scene.cycles.debug_use_spatial_splits = True


def _static_bvh(scene) -> None:
    scene.cycles.debug_bvh_type = "STATIC_BVH"


PATTERN_NODES = ("ShaderNodeTexNoise", "ShaderNodeTexVoronoi", "ShaderNodeTexWave", "ShaderNodeTexChecker",
                 "ShaderNodeTexBrick", "ShaderNodeTexMagic", "ShaderNodeTexGradient")


def _flat_patterns(scene) -> None:
    """Mute every procedural texture node: the upper bound of what baking them to images could save."""
    import bpy

    for material in bpy.data.materials:
        for node in material.node_tree.nodes if material.node_tree else ():
            if node.bl_idname in PATTERN_NODES:
                node.mute = True


SHORT_PATHS = ("render.max_bounces=4", "render.diffuse_bounces=2", "render.glossy_bounces=2",
               "render.transmission_bounces=4", "render.transparent_bounces=4")
MINIMAL_PATHS = ("render.max_bounces=2", "render.diffuse_bounces=1", "render.glossy_bounces=1",
                 "render.transmission_bounces=2", "render.transparent_bounces=2")
LEVERS = (
    Lever("spp32", ("render.samples=32",)),
    Lever("spp16", ("render.samples=16",)),
    Lever("spp8", ("render.samples=8",)),
    Lever("adaptive_0.01", ("render.adaptive_threshold=0.01",)),  # Blender's and Kubric's threshold
    Lever("adaptive_0.05", ("render.adaptive_threshold=0.05",)),
    Lever("adaptive_0.1_min16", ("render.adaptive_threshold=0.1", "render.adaptive_min_samples=16")),
    Lever("bounces_4_2_2", SHORT_PATHS),
    Lever("bounces_2_1_1", MINIMAL_PATHS),
    Lever("denoise_prefilter_fast", ("render.denoise_prefilter=fast",)),
    Lever("denoise_quality_balanced", ("render.denoise_quality=balanced",)),
    Lever("denoise_quality_fast", ("render.denoise_quality=fast",)),
    Lever("world_map_1024", tweak=_world_map(1024)),
    Lever("world_map_64", tweak=_world_map(64)),
    Lever("spatial_splits", tweak=_spatial_splits),
    Lever("static_bvh", tweak=_static_bvh),
    Lever("flat_patterns", tweak=_flat_patterns),
    Lever("threads_1", ("render.threads=1",)),
    Lever("beauty_only", annotations=False),  # the data render's share
)


@contextlib.contextmanager
def _tweaked(tweak: Callable | None):
    """Apply `tweak` to every scene `render_sample` builds, after the engine is configured."""
    if tweak is None:
        yield
        return
    from eventkubric.render import engine

    configure = engine.configure_engine

    def configure_then_tweak(scene, *args):
        device = configure(scene, *args)
        tweak(scene)
        return device

    with mock.patch.object(engine, "configure_engine", configure_then_tweak):
        yield


def _clip_events(frames: h5py.Group, cfg: Config, seed: int) -> np.ndarray:
    """Events of the clip upsampled as the pipeline does, with the sample's own contrast thresholds."""
    from eventkubric.upsample.fidelity_bench import _events
    from eventkubric.upsample.stream import upsample_frames

    return _events(upsample_frames(frames, cfg), cfg, seed)[0]


def _render(spec, traj, cfg: Config, lever: Lever, path: Path) -> dict:
    from eventkubric.render import render_sample

    with _tweaked(lever.tweak), h5py.File(path, "w") as h5file:
        timings = render_sample(spec, traj, cfg, h5file, annotations=lever.annotations)
    return timings


def _scores(path: Path, reference: dict, cfg: Config, seed: int) -> dict:
    from eventkubric.render.bench import psnr
    from eventkubric.upsample.fidelity import event_fidelity
    from eventkubric.upsample.stream import read_timestamps

    with h5py.File(path) as h5file:
        frames = h5file["frames"]
        rgb = frames["rgb"][:]
        out = {"psnr_db": psnr(rgb, reference["rgb"])}
        if reference["events"] is not None and frames["forward_flow"][0].any():
            events = _clip_events(frames, cfg, seed)
            keys = read_timestamps(frames)
            scores = event_fidelity(events, reference["events"], keys, *rgb.shape[1:3])
            out["count_ratio"] = scores["count_ratio"]
            out["pixel_correlation"] = min(scores["pixel_correlation_pos"], scores["pixel_correlation_neg"])
    return out


def meets_targets(scores: dict) -> bool:
    """True when image and (if measured) event fidelity are within the issue's targets."""
    low, high = TARGETS["count_ratio"]
    return (scores["psnr_db"] >= TARGETS["psnr_db"]
            and low <= scores.get("count_ratio", 1.0) <= high
            and scores.get("pixel_correlation", 1.0) >= TARGETS["pixel_correlation"])


def run_levers(size: int = 256, frames: int = 2, seed: int = 4, levers=LEVERS, preset: str = "eventkubric",
               base: tuple[str, ...] = ()) -> dict:
    """Speed-up and fidelity of each lever against the baseline (`preset` + `base`), as a JSON-able dict."""
    from eventkubric.scene import sample_scene, simulate

    cfg = load_config(preset, overrides=[*_size(size, frames), *base])
    spec = sample_scene(cfg, seed, 0)
    traj = simulate(spec, cfg)
    result = {"preset": preset, "base": list(base), "size": size, "frames": frames, "seed": seed,
              "objects": len(spec.objects), "reference_samples": REFERENCE_SAMPLES, "targets": TARGETS}
    with tempfile.TemporaryDirectory(prefix="eventkubric_levers_") as tmp:
        folder = Path(tmp)
        ref_cfg = load_config(preset, overrides=[*_size(size, frames), *base, f"render.samples={REFERENCE_SAMPLES}"])
        ref_path = folder / "reference.h5"
        result["reference_cpu_s_per_frame"] = _render(spec, traj, ref_cfg, Lever("reference"), ref_path)[
            "steady_cpu_s_per_frame"]
        with h5py.File(ref_path) as h5file:
            reference = {"rgb": h5file["frames/rgb"][:], "events": _clip_events(h5file["frames"], cfg, seed)}
        baseline_runs = [_render(spec, traj, cfg, Lever("baseline"), folder / "baseline.h5")]
        baseline_scores = _scores(folder / "baseline.h5", reference, cfg, seed)
        variants = {}
        for lever in levers:
            lever_cfg = load_config(preset, overrides=[*_size(size, frames), *base, *lever.overrides])
            timings = _render(spec, traj, lever_cfg, lever, folder / f"{lever.name}.h5")
            variants[lever.name] = {"overrides": list(lever.overrides),
                                    "cpu_s_per_frame": timings["steady_cpu_s_per_frame"],
                                    **_scores(folder / f"{lever.name}.h5", reference, lever_cfg, seed)}
        baseline_runs.append(_render(spec, traj, cfg, Lever("baseline"), folder / "baseline.h5"))
    baseline_cpu = min(r["steady_cpu_s_per_frame"] for r in baseline_runs)
    result["baseline"] = {"cpu_s_per_frame": baseline_cpu, "device": baseline_runs[0]["device"], **baseline_scores}
    result["baseline"]["meets_targets"] = meets_targets(baseline_scores)
    for scores in variants.values():
        scores["speedup"] = baseline_cpu / scores["cpu_s_per_frame"]
        scores["meets_targets"] = meets_targets(scores)
    result["levers"] = variants
    return _rounded(result)


def _size(size: int, frames: int) -> list[str]:
    return [f"render.width={size}", f"render.height={size}", f"render.num_frames={frames}"]


def _rounded(value):
    if isinstance(value, float):
        return round(value, 4)
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    return value
