"""Stage 3: render one sample with Cycles, one frame at a time, into an open sample file."""

from __future__ import annotations

import contextlib
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np

from eventkubric.config.settings import Config
from eventkubric.contract.schema import FRAME_PASSES, RADIANCE, RGB, Field
from eventkubric.errors import InputError
from eventkubric.render import blender_scene, engine
from eventkubric.render import passes as exr_passes
from eventkubric.render.previews import write_previews
from eventkubric.render.writer import FrameWriter
from eventkubric.scene.spec import SceneSpec, Trajectories

RENDER_PASSES = ("all", "beauty", "annotations")  # what `render_sample(passes=...)` renders of each frame
BEAUTY_PASSES = (RGB, RADIANCE)
DATA_PASSES = tuple(f for f in FRAME_PASSES if f not in BEAUTY_PASSES)

def sampling_seed(rng: np.random.Generator) -> int:
    """Cycles' sampling seed, fixed for the whole video: the first draw of the render stage's generator."""
    return int(rng.integers(0, 2**31 - 1))


def render_sample(spec: SceneSpec, traj: Trajectories, cfg: Config, h5file: h5py.File, *, cycles_seed: int,
                  passes: str = "all", preview_dir: str | Path | None = None, threads: int = 0,
                  on_frame: Callable[[int], None] | None = None) -> dict:
    """Render every frame of `spec` and write `frames/*`, `camera/*`, `objects/*` and attrs to `h5file`.

    Each frame is rendered twice: the beauty (cfg.render.samples, filtered, denoised if asked) and a
    1-sample data render for the annotation passes. `passes` renders only one of them (RENDER_PASSES):
    "beauty" leaves the annotations at the contract's fill values, "annotations" leaves radiance and rgb
    at zero — depth, flow and segmentation for a fraction of the cost, e.g. to check a scene's geometry
    and motion (`eventkubric render --passes annotations`). `cycles_seed` is Cycles'
    sampling seed: the chain draws it from the render stage's generator (`sampling_seed`); the fidelity
    bench renders a second time with another seed to measure render noise.
    `threads` > 0 fixes Cycles' CPU thread count (a runtime setting: the pixels are the same).
    With `preview_dir`, PNG previews of every frame are written there (`eventkubric render` does;
    `eventkubric-gen` does not: `eventkubric preview` shows any sample). `on_frame(k)` is called once
    k frames are written (gen's progress lines).
    Returns wall and CPU seconds per phase (build, beauty, data, write) and the device used.
    """
    if passes not in RENDER_PASSES:
        raise InputError(f"render passes '{passes}' are unknown; use one of {', '.join(RENDER_PASSES)}")
    clock = _Clock()
    with clock("build"):
        scene = blender_scene.build_scene(spec, traj, cfg.render.hdri_sun_lamp)  # validates inputs and assets before anything is written
        size = (spec.camera.width, spec.camera.height)
        device = engine.configure_engine(scene, cfg.render, size, cycles_seed, threads)
        writer = FrameWriter(h5file, spec, traj, cfg.output.compression_level)
        rays = exr_passes.ray_lengths(np.asarray(traj.intrinsics, dtype=np.float64), *size)
        blank_beauty, blank = (_blank(group, spec) for group in (BEAUTY_PASSES, DATA_PASSES))
    with tempfile.TemporaryDirectory(prefix="eventkubric_render_") as tmp:
        beauty_path, data_path = Path(tmp) / "beauty.exr", Path(tmp) / "data.exr"
        for k in range(spec.num_frames):
            scene.frame_set(blender_scene.blender_frame(k))
            with clock("beauty"):
                if passes != "annotations":
                    engine.use_beauty(scene, cfg.render)
                    arrays = exr_passes.beauty_frame(engine.render_to(scene, beauty_path))
                else:
                    arrays = dict(blank_beauty)
            with clock("data"):
                if passes != "beauty":
                    engine.use_data(scene)
                    arrays.update(exr_passes.data_frame(engine.render_to(scene, data_path), rays))
                else:
                    arrays.update(blank)
            with clock("write"):
                writer.write(k, arrays)
                if preview_dir is not None:
                    write_previews(Path(preview_dir), k, arrays)
            if on_frame is not None:
                on_frame(k + 1)
    timings = clock.totals()
    timings["seconds_per_frame"] = timings["total_s"] / spec.num_frames
    timings["steady_cpu_s_per_frame"] = clock.steady_cpu_per_frame(("beauty", "data"))
    timings["device"] = device
    timings["num_frames"] = spec.num_frames
    return timings


class _Clock:
    """Wall and process CPU seconds per phase; CPU time stays meaningful on a shared, busy machine."""

    def __init__(self):
        self.wall: dict[str, float] = {}
        self.cpu: dict[str, float] = {}
        self.cpu_calls: dict[str, list[float]] = {}

    @contextlib.contextmanager
    def __call__(self, phase: str):
        wall, cpu = time.perf_counter(), time.process_time()
        try:
            yield
        finally:
            self.wall[phase] = self.wall.get(phase, 0.0) + time.perf_counter() - wall
            spent = time.process_time() - cpu
            self.cpu[phase] = self.cpu.get(phase, 0.0) + spent
            self.cpu_calls.setdefault(phase, []).append(spent)

    def steady_cpu_per_frame(self, phases: tuple[str, ...]) -> float:
        """Mean CPU seconds per frame of `phases` after the first frame, whose render also syncs the scene
        into Cycles (BVH, shaders, world map): the per-frame cost of a long video."""
        per_frame = np.sum([self.cpu_calls.get(p, [0.0]) for p in phases], axis=0)
        return float(np.mean(per_frame[1:] if len(per_frame) > 1 else per_frame))

    def totals(self) -> dict:
        out = {f"{p}_s": v for p, v in self.wall.items()} | {f"{p}_cpu_s": v for p, v in self.cpu.items()}
        out["total_s"], out["total_cpu_s"] = sum(self.wall.values()), sum(self.cpu.values())
        return out


def _blank(fields: tuple[Field, ...], spec: SceneSpec) -> dict[str, np.ndarray]:
    """One frame of each pass not rendered, at the contract's dtype and fill value."""
    H, W = spec.camera.height, spec.camera.width
    return {f.name: np.full(f.frame_shape(H, W), f.fill, f.dtype) for f in fields}
