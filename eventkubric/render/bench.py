"""`eventkubric bench render`: render cost per frame, annotation overhead, denoised 16 vs 64 samples.

All figures are measured side by side in one process on the same scenes (scene stage, seed 0, index 0),
because these machines are shared and absolute times drift; ratios are given on process CPU time too,
which a busy machine inflates far less than wall time.
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

import h5py
import numpy as np

from eventkubric.config import Config, load_config

PRESETS = {"smoke": 2, "preview": 1}  # preset -> repeats of each variant (ABBA order, best time kept)


def _scene(cfg: Config):
    from eventkubric.scene import sample_scene, simulate

    spec = sample_scene(cfg, cfg.dataset.seed, 0)
    return spec, simulate(spec, cfg)


def _render(spec, traj, cfg: Config, folder: Path, name: str, annotations: bool = True) -> tuple[dict, np.ndarray]:
    """Timings and the rgb frames of one render into a scratch sample file."""
    from eventkubric.render.stage import render_sample

    with h5py.File(folder / f"{name}.h5", "w") as h5file:
        timings = render_sample(spec, traj, cfg, h5file, annotations=annotations)
        rgb = h5file["frames/rgb"][:]
    return timings, rgb


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio in dB of two uint8 images/videos."""
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float("inf") if mse == 0 else float(10.0 * np.log10(255.0**2 / mse))


def _with_render(cfg: Config, **changes) -> Config:
    return dataclasses.replace(cfg, render=dataclasses.replace(cfg.render, **changes))


def _best(runs: list[dict]) -> dict:
    """Per-key minimum over repeated runs: the least disturbed measurement on a shared machine."""
    return {key: min(r[key] for r in runs) if isinstance(runs[0][key], float) else runs[0][key]
            for key in runs[0]}


def _annotation_overhead(preset: str, repeats: int, quick: bool, folder: Path) -> dict:
    cfg = load_config(preset)
    if quick:
        cfg = _with_render(cfg, num_frames=min(cfg.render.num_frames, 4))
    spec, traj = _scene(cfg)
    runs = {False: [], True: []}
    for annotations in (i % 4 in (1, 2) for i in range(2 * repeats)):  # beauty, full, full, beauty, ...
        runs[annotations].append(_render(spec, traj, cfg, folder, f"{preset}_{annotations}", annotations)[0])
    beauty, full = _best(runs[False]), _best(runs[True])
    size = f"{spec.camera.width}x{spec.camera.height}"
    return {
        f"{preset}_frames": spec.num_frames,
        f"{preset}_size": size,
        f"{preset}_samples": cfg.render.samples,
        f"{preset}_objects": len(spec.objects),
        f"{preset}_seconds_per_frame": full["seconds_per_frame"],
        f"{preset}_cpu_seconds_per_frame": full["total_cpu_s"] / spec.num_frames,
        f"{preset}_beauty_only_seconds_per_frame": beauty["seconds_per_frame"],
        f"{preset}_beauty_only_cpu_seconds_per_frame": beauty["total_cpu_s"] / spec.num_frames,
        f"{preset}_data_pass_cpu_seconds_per_frame": full["data_cpu_s"] / spec.num_frames,
        f"{preset}_scene_build_seconds": full["build_s"],
        f"{preset}_full_to_beauty_ratio": full["total_s"] / beauty["total_s"],
        f"{preset}_full_to_beauty_cpu_ratio": full["total_cpu_s"] / beauty["total_cpu_s"],
        "device": full["device"],
    }


def _denoise_samples(quick: bool, folder: Path) -> dict:
    """Denoised 16 vs 64 samples on the preview scene: cost per frame and PSNR between the two."""
    cfg = load_config("preview")
    cfg = _with_render(cfg, num_frames=2 if quick else 4, denoise=True)
    spec, traj = _scene(cfg)
    low, low_rgb = _render(spec, traj, _with_render(cfg, samples=16), folder, "spp16", annotations=False)
    high, high_rgb = _render(spec, traj, _with_render(cfg, samples=64), folder, "spp64", annotations=False)
    return {
        "denoised_16spp_seconds_per_frame": low["beauty_s"] / spec.num_frames,
        "denoised_64spp_seconds_per_frame": high["beauty_s"] / spec.num_frames,
        "denoised_16spp_cpu_seconds_per_frame": low["beauty_cpu_s"] / spec.num_frames,
        "denoised_64spp_cpu_seconds_per_frame": high["beauty_cpu_s"] / spec.num_frames,
        "denoised_64_to_16_cpu_cost_ratio": high["beauty_cpu_s"] / low["beauty_cpu_s"],
        "denoised_16_vs_64_psnr_db": psnr(low_rgb, high_rgb),
    }


def run_benchmark(quick: bool = False) -> dict:
    with tempfile.TemporaryDirectory(prefix="eventkubric_bench_render_") as tmp:
        folder = Path(tmp)
        warm = _with_render(load_config("smoke"), num_frames=2)
        _render(*_scene(warm), warm, folder, "warmup")  # one-off process start-up costs out of the figures
        result = {"quick": quick, "annotation_overhead_target": 1.3}
        for preset, repeats in PRESETS.items():
            result.update(_annotation_overhead(preset, repeats, quick, folder))
        result.update(_denoise_samples(quick, folder))
    return result
