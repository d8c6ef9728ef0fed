"""`eventkubric bench paper --samples N [--frames F]`: the paper preset over its distribution, not one seed.

One scene says little about a preset whose draws differ in object count, materials, camera path and
HDRI: seed 11 once cost 2.3x seed 4 per frame, and seed 4's floor came out 13 % darker than a converged
render while another seed looked fine. So the first N of a fixed list of draws (`DRAWS`, (dataset seed,
index) as gen makes them) are each measured as gen renders them — the whole clip simulated, cut to its
first F frames (`paper.simulate_first_frames`, as `bench steps` does), then render, tracks, upsample,
events and pack — and reported per draw and as median / p90 / worst:
- render process-CPU seconds per frame (frames after the first: the first also builds and syncs);
- the whole sample's CPU seconds and its wall time on 2 cores, a PROJECTION (render: the first frame
  as measured plus the steady rate for the others; upsample and events by intervals): the render's and
  the upsampler's CPU spread over both cores, the other stages at their measured wall (`projected_wall_s`);
- frame 0 against a pure render of it (`REFERENCE_SAMPLES`, adaptive sampling off): sRGB PSNR and the
  floor's mean brightness ratio (`image_bias`);
- events per frame interval, and the packed file's stored bytes per frame by dataset (events: bytes per
  event) with the paper-size total they project to; the same events in each event layout, side by side.
"""

from __future__ import annotations

import copy
import os
import shutil
import tempfile
from pathlib import Path

import h5py
import numpy as np

from eventkubric.bench.image_bias import floor_mask, image_scores
from eventkubric.bench.paper import PRESET, make_clip, project, simulate_first_frames
from eventkubric.config.settings import Config, load_config
from eventkubric.contract.codecs import read_frames
from eventkubric.contract.event_codec import LAYOUTS, event_storage, write_block_events
from eventkubric.contract.event_window import EventWindow
from eventkubric.contract.schema import ATTR, DEPTH, EVENTS, NORMALS, RADIANCE, RGB, SEGMENTATION
from eventkubric.errors import InputError
from eventkubric.generate.chain import Render, SampleKey, Scene, run_chain

# Chosen once: the two scenes the issue names (seed 4: `bench render`'s; seed 11: the slow one), then
# the first six samples of a dataset of seed 0 (`eventkubric-gen --seed 0 --num-samples 6`).
DRAWS = (SampleKey(4, 0), SampleKey(11, 0), *(SampleKey(0, index) for index in range(6)))
FRAMES = 2
REFERENCE_SAMPLES = 256
CORES = 2
QUICK = ("render.width=64", "render.height=64")


def reference_frame(cfg: Config, key: SampleKey, path: Path, samples: int) -> dict[str, np.ndarray]:
    """Frame 0 of `key` rendered with `samples` samples everywhere (adaptive sampling off)."""
    ref_cfg = copy.deepcopy(cfg)
    ref_cfg.render.samples, ref_cfg.render.adaptive_threshold, ref_cfg.render.adaptive_min_samples = samples, 0.0, 0
    simulated, clip = simulate_first_frames(ref_cfg, key, 1)
    with h5py.File(path, "w") as h5:
        frames = run_chain([Render(h5)], simulated, clip, key)
        return {RGB.name: frames[RGB.name][0], RADIANCE.name: frames[RADIANCE.name][0]}


def stored_per_frame(path: Path, frames: int) -> dict[str, float]:
    """Stored bytes per frame of each dataset of a packed clip; the events as bytes per event."""
    sizes: dict[str, int] = {}
    with h5py.File(path, "r") as h5:
        h5.visititems(lambda name, obj: sizes.__setitem__(name, obj.id.get_storage_size())
                      if isinstance(obj, h5py.Dataset) else None)
        events = int(h5[EVENTS].attrs.get("num_events", 0))
    out = {key: round(size / frames, 1) for key, size in sorted(sizes.items()) if not key.startswith(EVENTS)}
    out["events_bytes_per_event"] = round(sum(s for k, s in sizes.items() if k.startswith(EVENTS)) / max(events, 1), 3)
    return out


def bytes_per_event_by_layout(path: Path) -> dict[str, float]:
    """Stored bytes per event of the packed clip's events written in each event layout (the format 4 one
    gen writes, the format 2-3 one before it), at the sample file's compression."""
    with h5py.File(path, "r") as h5:
        window = EventWindow(h5)
        events, ms_to_idx, width = window.read(0, len(window)), window.ms_to_idx, int(h5.attrs[ATTR.width])
    out = {}
    for name, layout in LAYOUTS.items():
        with h5py.File(f"{name}.h5", "w", driver="core", backing_store=False) as h5:
            group = write_block_events(h5, events, ms_to_idx, width, layout, **event_storage(5))
            out[name] = round(sum(group[k].id.get_storage_size() for k in group) / max(len(events), 1), 3)
    return out


def projected_mb(per_frame: dict[str, float], events_per_interval: float, full: int) -> float:
    """Paper-size MB of a sample storing `per_frame` bytes per frame and its events at that rate."""
    frames = sum(v for k, v in per_frame.items() if k != "events_bytes_per_event") * full
    return round((frames + per_frame["events_bytes_per_event"] * events_per_interval * (full - 1)) / 1e6, 1)


def scene_facts(cfg: Config, key: SampleKey, work: h5py.File) -> dict:
    """What may make a draw slow: its objects, metals, HDRI, the camera's clearance and how much of
    frame 0 objects cover (the dome behind them costs one camera ray a pixel)."""
    spec = run_chain([Scene()], key, cfg, key)
    return {"objects": len(spec.objects), "metal_objects": sum(o.material.kind == "metal" for o in spec.objects),
            "hdri": Path(spec.environment.hdri_path).name if spec.environment.hdri_path else None,
            "camera_motion": spec.camera.motion,
            "camera_clearance_m": round(float(work.attrs.get(ATTR.camera_clearance, float("nan"))), 2),
            "object_share": round(float((read_frames(work[SEGMENTATION.key], 0) > 0).mean()), 3)}


SPREAD_STAGES = ("render", "upsample")  # keep every core busy: Blender's threads; the upsampler's lanes


def projected_wall_s(stage_cpu_s: dict[str, float], wall_s: float, stage_wall_s: dict[str, float]) -> float:
    """Wall seconds of one sample made alone on CORES cores, from its projected stage times: SPREAD_STAGES
    take their CPU over the cores, the others (scene, simulate, tracks, events, pack: one core each) their
    own wall time. Dividing all CPU by the cores had projected seed 11 at 38.8 min when it took 46.2
    (measured end to end with the upsampler on one core, docs/pipeline.md)."""
    spread = sum(stage_cpu_s.get(stage, 0.0) for stage in SPREAD_STAGES)
    return spread / CORES + wall_s - sum(stage_wall_s.get(stage, 0.0) for stage in SPREAD_STAGES)


def measure_draw(cfg: Config, key: SampleKey, frames: int, folder: Path, reference_samples: int) -> dict:
    """One draw: its clip through the chain, frame 0 against the pure render, the projections."""
    full = cfg.render.num_frames
    measured = make_clip(folder, frames, key, cfg)
    with h5py.File(folder / "work.h5", "r") as h5:
        mask = floor_mask(*(read_frames(h5[f.key], 0) for f in (SEGMENTATION, NORMALS, DEPTH)))
        rgb, radiance = read_frames(h5[RGB.key], 0), read_frames(h5[RADIANCE.key], 0)
        facts = scene_facts(cfg, key, h5)
    ref = reference_frame(cfg, key, folder / "reference.h5", reference_samples)
    steady = measured["render_steady_cpu_s_per_frame"]
    by_stage = project(measured, frames, full)
    render_cpu = measured["stage_cpu_s"]["render"] + steady * (full - frames)
    cpu = by_stage["cpu_s"] - by_stage["stage_cpu_s"]["render"] + render_cpu
    stage_cpu = {**by_stage["stage_cpu_s"], "render": render_cpu}
    wall = projected_wall_s(stage_cpu, by_stage["wall_s"], by_stage["stage_wall_s"])
    intervals = max(frames - 1, 1)
    per_frame = stored_per_frame(folder / "packed.h5", frames)
    return {"seed": key.seed, "index": key.index, **facts, "render_cpu_s_per_frame": steady,
            "render_cpu_s_first_frame": round(measured["stage_cpu_s"]["render"] - steady * (frames - 1), 1),
            "projected_cpu_s": round(cpu, 1),
            "projected_stage_cpu_s": {stage: round(seconds, 1) for stage, seconds in stage_cpu.items()},
            "projected_stage_wall_s": by_stage["stage_wall_s"],
            "projected_wall_min_2_cores": round(wall / 60, 1),
            **image_scores(rgb, radiance, ref[RGB.name], ref[RADIANCE.name], mask),
            "events_per_interval": round(measured["num_events"] / intervals),
            "stored_bytes_per_frame": per_frame,
            "events_bytes_per_event_by_layout": bytes_per_event_by_layout(folder / "packed.h5"),
            "projected_sample_mb": projected_mb(per_frame, measured["num_events"] / intervals, full)}


def summarise(draws: list[dict]) -> dict:
    """Median and p90 of every per-draw figure, the lowest PSNR and the largest floor bias."""
    keys = ("render_cpu_s_per_frame", "projected_wall_min_2_cores", "psnr_db", "events_per_interval",
            "projected_sample_mb")
    out = {key: {"median": round(float(np.median([d[key] for d in draws])), 2),
                 "p90": round(float(np.percentile([d[key] for d in draws], 90)), 2)} for key in keys}
    out["psnr_db"]["min"] = min(d["psnr_db"] for d in draws)
    out["floor_brightness_bias_max"] = round(max(abs(d["floor_brightness_ratio"] - 1.0) for d in draws
                                                 if np.isfinite(d["floor_brightness_ratio"])), 4) \
        if any(np.isfinite(d["floor_brightness_ratio"]) for d in draws) else None
    datasets = sorted({k for d in draws for k in d["stored_bytes_per_frame"]})
    out["stored_bytes_per_frame_median"] = {k: round(float(np.median([d["stored_bytes_per_frame"].get(k, 0)
                                                                      for d in draws])), 1) for k in datasets}
    out["events_bytes_per_event_by_layout_median"] = {
        name: round(float(np.median([d["events_bytes_per_event_by_layout"][name] for d in draws])), 3)
        for name in LAYOUTS}
    out["all_within_bounds"] = all(d["within_bounds"] for d in draws)
    return out


def run_distribution(samples: int, frames: int = FRAMES, overrides: tuple[str, ...] = (),
                     reference_samples: int = REFERENCE_SAMPLES, keep: Path | None = None) -> dict:
    """The first `samples` draws of DRAWS, `frames` frames each, at the preset (plus `overrides`); with
    `keep`, each draw's packed clip is kept there as seed_S_index_I.h5 (to measure codecs on)."""
    if not 1 <= samples <= len(DRAWS):
        raise InputError(f"--samples must be in 1..{len(DRAWS)} (the listed draws), got {samples}")
    cfg = load_config(PRESET, overrides=list(overrides))
    if not 2 <= frames <= cfg.render.num_frames:
        raise InputError(f"--frames must be in 2..{cfg.render.num_frames}, got {frames}")
    result: dict = {"preset": PRESET, "overrides": list(overrides), "size": cfg.render.width, "frames": frames,
                    "reference_samples": reference_samples, "cores": len(os.sched_getaffinity(0)),
                    "load_average_at_start": round(os.getloadavg()[0], 2),
                    "note": f"measured on the first {frames} frames of each draw; projected_* scale them to "
                            f"{cfg.render.num_frames} frames: PROJECTIONS, not measurements"}
    draws = []
    for key in DRAWS[:samples]:
        with tempfile.TemporaryDirectory(prefix="eventkubric-bench-draws-") as tmp:
            draws.append(measure_draw(cfg, key, frames, Path(tmp), reference_samples))
            if keep is not None:
                keep.mkdir(parents=True, exist_ok=True)
                shutil.move(Path(tmp) / "packed.h5", keep / f"seed_{key.seed}_index_{key.index}.h5")
    result.update(load_average_at_end=round(os.getloadavg()[0], 2), draws=draws, summary=summarise(draws))
    return result


def run_benchmark(samples: int, frames: int | None = None, quick: bool = False) -> dict:
    """`bench paper --samples N`; `--quick`: at 64x64."""
    return run_distribution(samples, frames or FRAMES, QUICK if quick else ())
