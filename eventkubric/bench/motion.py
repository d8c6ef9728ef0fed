"""Motion bench (`eventkubric bench motion`): how often the paper preset's samples break the <= 1 px bound.

Per scene of the paper distribution: scene, simulate and the 1-sample data render only (no beauty render),
at a reduced size, flows scaled to the preset's size (flow in pixels is proportional to the image width);
then each interval's sub-frame count as the upsampler picks it, the intervals where the cap stops it short
of the bound, the largest motion, the share of pixel-intervals stepping more than the bound, the camera's
clearance from the objects, its fastest turn and the nearest rendered depth. Once as MOVi-F draws the
camera (`scene.camera.min_clearance = 0`, `max_turn_rate = 0`) and once with the preset's redraws; a scene
whose camera was not redrawn is the same render both times and is rendered once. Further scenes, not
rendered, give how often MOVi-F's camera comes nearer than the clearance or turns faster than the
preset allows (`clearance_survey`).
"""

from __future__ import annotations

import logging
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from eventkubric.config.settings import Config, load_config
from eventkubric.contract.schema import FRAMES
from eventkubric.errors import EventKubricError
from eventkubric.generate.chain import Render, SampleKey, Scene, Simulate, Simulated, run_chain
from eventkubric.scene.camera import clip_duration_s, peak_turn_rate
from eventkubric.upsample.schedule import MotionTally, motion_map, subframe_count

PRESET = "eventkubric"
SEED = 11  # `eventkubric-gen --seed 11`: the sample is index 0


def frame_motion(frames: h5py.Group, cfg: Config, scale: float) -> dict:
    """The schedule's view of rendered frames whose flows are `scale` times smaller than at cfg's size."""
    tally = MotionTally(cfg.upsample.max_motion_px)
    timestamps, peaks = frames["timestamps"][:], []
    for k in range(len(timestamps) - 1):
        motion = scale * motion_map(frames["forward_flow"][k], frames["backward_flow"][k + 1])
        peaks.append(float(motion.max(initial=0.0)))
        tally.add(motion, subframe_count(peaks[-1], cfg.upsample, int(timestamps[k + 1] - timestamps[k])))
    depth = frames["depth"][:]
    return {"capped_intervals": tally.capped_intervals, "intervals": tally.intervals,
            "max_motion_px": max(peaks), "median_interval_motion_px": float(np.median(peaks)),
            "excess_fraction": tally.excess_fraction, "max_step_px": tally.max_step_px,
            "min_depth_m": float(depth[np.isfinite(depth)].min(initial=np.inf))}


MOVI_F_CAMERA = ["scene.camera.min_clearance=0", "scene.camera.max_turn_rate=0"]  # "before": no redraws


def _at_size(cfg: Config, size: int) -> Config:
    """The preset at size² pixels with cfg's camera redraw settings (the image size changes nothing else of
    a scene)."""
    camera = cfg.scene.camera
    return load_config(PRESET, overrides=[f"render.width={size}", f"render.height={size}",
                                          f"scene.camera.min_clearance={camera.min_clearance}",
                                          f"scene.camera.max_turn_rate={camera.max_turn_rate}"])


def _render_motion(scene: Simulated, cfg: Config, key: SampleKey, size: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="eventkubric_motion_") as tmp, \
            h5py.File(Path(tmp) / "frames.h5", "w") as h5:
        run_chain([Render(h5, passes="annotations")], scene, _at_size(cfg, size), key)
        return frame_motion(h5[FRAMES], cfg, cfg.render.width / size)


def turn_rate(scene: Simulated) -> float:
    """The scene's camera's fastest turn, deg/s (`scene.camera.max_turn_rate` bounds it)."""
    return peak_turn_rate(scene.spec.camera, clip_duration_s(scene.spec.num_frames, scene.spec.fps))


def _simulated(cfg: Config, key: SampleKey, size: int) -> Simulated:
    return run_chain([Scene(), Simulate()], key, _at_size(cfg, size), key)


def measure(keys: list[SampleKey], size: int) -> list[dict]:
    """One row per scene: before (MOVi-F camera) and after (the preset's clearance and turn rate)."""
    after_cfg = load_config(PRESET)
    before_cfg = load_config(PRESET, overrides=MOVI_F_CAMERA)
    rows = []
    for key in keys:
        started = time.perf_counter()
        row: dict = {"seed": key.seed, "index": key.index}
        before = _simulated(before_cfg, key, size)
        after = _simulated(after_cfg, key, size)
        row["motion"] = before.spec.camera.motion
        row["before"] = {"clearance_m": before.trajectories.extra["camera_clearance"],
                         **_render_motion(before, before_cfg, key, size)}
        redraws = after.trajectories.extra["camera_redraws"]
        redrawn = redraws or after.spec != before.spec  # a turn-rate redraw happens in the scene stage
        row["turn_rate_deg_s"] = {"before": turn_rate(before), "after": turn_rate(after)}
        row["after"] = {"clearance_m": after.trajectories.extra["camera_clearance"], "redraws": redraws,
                        **(_render_motion(after, after_cfg, key, size) if redrawn else
                           {k: v for k, v in row["before"].items() if k != "clearance_m"})}
        row["seconds"] = time.perf_counter() - started
        rows.append(row)
    return rows


def summary(rows: list[dict], variant: str) -> dict:
    """Over the scenes: how many hit the cap, intervals capped, pixel-interval share over the bound."""
    parts = [row[variant] for row in rows]
    return {"scenes_capped": sum(p["capped_intervals"] > 0 for p in parts),
            "intervals_capped": sum(p["capped_intervals"] for p in parts),
            "intervals": sum(p["intervals"] for p in parts),
            "excess_fraction_mean": float(np.mean([p["excess_fraction"] for p in parts])),
            "max_motion_px": max(p["max_motion_px"] for p in parts),
            "max_turn_rate_deg_s": max(row["turn_rate_deg_s"][variant] for row in rows),
            "min_clearance_m": min(p["clearance_m"] for p in parts)}


def clearance_survey(keys: list[SampleKey]) -> dict:
    """MOVi-F's first camera draws without rendering: how near each comes to an object (m). A scene that
    cannot be made (an error gen would not retry either) is listed under `failed` and left out."""
    cfg = load_config(PRESET, overrides=MOVI_F_CAMERA)
    clearances, turn_rates, failed = {}, {}, {}
    for key in keys:
        try:
            scene = run_chain([Scene(), Simulate()], key, cfg, key)
        except EventKubricError as exc:
            failed[key.index] = f"{type(exc).__name__}: {exc}"
            continue
        clearances[key.index] = scene.trajectories.extra["camera_clearance"]
        turn_rates[key.index] = turn_rate(scene)
    preset = load_config(PRESET).scene.camera
    return {"scenes": len(clearances), "clearance_m": clearances, "turn_rate_deg_s": turn_rates, "failed": failed,
            "below_min_clearance": sum(c < preset.min_clearance for c in clearances.values()),
            "below_0.1_m": sum(c < 0.1 for c in clearances.values()),
            "above_max_turn_rate": sum(r > preset.max_turn_rate > 0 for r in turn_rates.values())}


def run_benchmark(quick: bool) -> dict:
    logging.getLogger("eventkubric.upsample.schedule").setLevel(logging.ERROR)  # one warning per capped interval
    scenes, surveyed, size = (2, 4, 32) if quick else (20, 100, 64)
    rows = measure([SampleKey(SEED, index) for index in range(scenes)], size)
    survey = clearance_survey([SampleKey(SEED, index) for index in range(scenes, scenes + surveyed)])
    return {"scenes": rows, "render_size": size, "scale_to_preset": load_config(PRESET).render.width / size,
            "before": summary(rows, "before"), "after": summary(rows, "after"), "clearance_survey": survey}
