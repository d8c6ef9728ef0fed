"""`eventkubric bench tracks`: time to compute tracks for a preview-size and a paper-size sample.

Inputs are closed-form ray-cast scenes (eventkubric.tracks.analytic) written frame by frame into a
compressed sample file, as the render stage writes them, so the timing includes reading the passes
back. Peak Python/numpy memory during the track computation is reported to show it stays bounded.
"""

from __future__ import annotations

import tempfile
import time
import tracemalloc
from pathlib import Path

import h5py
import numpy as np

from eventkubric.config import TracksConfig
from eventkubric.seeding import stage_rng
from eventkubric.tracks.analytic import rolling_scene
from eventkubric.tracks.checks import depth_errors, flow_errors
from eventkubric.tracks.compute import compute_tracks

SIZES = {"preview": (128, 128, 24), "paper": (512, 512, 96)}
QUICK_SIZES = {"preview": (64, 64, 12), "paper": (128, 128, 24)}


def _measure(name: str, size: tuple[int, int, int], num_tracks: int, folder: Path) -> dict:
    width, height, frames = size
    scene = rolling_scene(width, height, frames, camera_move=3.0)
    path = folder / f"{name}.h5"
    with h5py.File(path, "w") as h5:
        scene.write(h5, flow=True)
    cfg = TracksConfig(num_tracks=num_tracks)
    with h5py.File(path, "r") as h5:
        tracemalloc.start()
        start = time.perf_counter()
        tracks = compute_tracks(h5, cfg, stage_rng(0, 0, "tracks"))
        seconds = time.perf_counter() - start
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        flow = flow_errors(tracks, h5["frames/forward_flow"], h5["frames/segmentation"])
        depth = depth_errors(tracks, h5["frames/depth"], h5["frames/segmentation"])
    return {
        f"{name}_size": f"{width}x{height}x{frames}",
        f"{name}_num_tracks": tracks.num_tracks,
        f"{name}_seconds": round(seconds, 3),
        f"{name}_peak_mib": round(peak / 2**20, 1),
        f"{name}_visible_fraction": round(float(tracks.visible.mean()), 3),
        f"{name}_flow_median_error_px": float(np.median(flow)),
        f"{name}_depth_within_1pct": round(float(np.mean(depth < 0.01)), 4),
    }


def run_benchmark(quick: bool = False) -> dict:
    """Seconds (and peak memory) to compute 2048 tracks per sample size; render time is measured elsewhere."""
    result: dict = {"inputs": "analytic ray-cast scene (floor, wall, rolling ball, spinning box), "
                              "compressed HDF5 read frame by frame"}
    with tempfile.TemporaryDirectory(prefix="ek_tracks_bench_") as folder:
        for name, size in (QUICK_SIZES if quick else SIZES).items():
            result.update(_measure(name, size, 2048, Path(folder)))
    return result
