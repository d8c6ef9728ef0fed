"""The stage chain of one sample: scene -> simulate -> render -> tracks -> upsample -> events -> pack.

Every stage is called the same way, `stage.run(input, cfg, rng)`, with the sample's own generator for
that stage, `stage_rng(seed, index, stage.name)`: no stage seeds itself, and changing one stage never
shifts the random numbers of another (nor does their order). Each stage works on its input only: the
render's frames group carries the work file that tracks annotates and the upsampler reads. What differs between callers (which work file, PNG previews, a
beauty-only render) is given to a stage when it is made, so gen, `eventkubric
render` and the benches run this one chain, or a prefix or suffix of it, instead of writing it out again.
Stages import their packages when they run: the parent of a worker pool never loads Blender or torch.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from eventkubric import __version__
from eventkubric.config.settings import Config
from eventkubric.contract.schema import ANNOTATIONS, ATTR, FRAMES, annotation_key
from eventkubric.generate import crash
from eventkubric.seeding import stage_rng

if TYPE_CHECKING:
    import h5py

    from eventkubric.generate.progress import SampleProgress
    from eventkubric.scene import SceneSpec, Trajectories

STAGES = ("scene", "simulate", "render", "tracks", "upsample", "events", "pack")


def generator(stage: str, seed: int, index: int) -> np.random.Generator:
    """The generator the chain hands `stage` for sample (seed, index), for a caller that runs one stage
    alone (a bench, a test) and must see the same random numbers as gen."""
    if stage not in STAGES:
        raise ValueError(f"no stage '{stage}'; the chain's stages are {', '.join(STAGES)}")
    return stage_rng(seed, index, stage)


class StageClock:
    """Wall and process-CPU seconds per stage, and the stage this process is in, named if the process
    crashes there and told to `progress` (gen's per-sample progress lines) when given."""

    def __init__(self, progress: SampleProgress | None = None) -> None:
        self.timings: dict[str, float] = {}
        self.cpu: dict[str, float] = {}
        self._last, self._last_cpu, self.current = time.perf_counter(), time.process_time(), ""
        self.progress = progress

    def enter(self, stage: str) -> None:
        """Charge the time since the last call to the stage that just ended; `stage` ('' for none) begins."""
        now, cpu = time.perf_counter(), time.process_time()
        if self.current:
            self.charge(self.current, now - self._last, cpu - self._last_cpu)
        self._last, self._last_cpu, self.current = now, cpu, stage
        if stage:
            crash.mark_stage(stage)
            if self.progress is not None:
                self.progress.stage(stage)

    def charge(self, stage: str, seconds: float, cpu_seconds: float = 0.0) -> None:
        self.timings[stage] = self.timings.get(stage, 0.0) + seconds
        self.cpu[stage] = self.cpu.get(stage, 0.0) + cpu_seconds

    def lend(self, stage: str, seconds: float, cpu_seconds: float = 0.0) -> None:
        """Move `seconds` of the running stage to `stage` (the upsampler runs inside the events stage)."""
        self.charge(stage, seconds, cpu_seconds)
        self.charge(self.current, -seconds, -cpu_seconds)


class TimedStream:
    """The upsampler's lazy frame stream, timed apart from the event stage that pulls it; with `timestamps`
    (the rendered frames') and a clock reporting progress, the intervals done are reported as it goes."""

    def __init__(self, iterator: Iterator[tuple[int, np.ndarray]], clock: StageClock | None,
                 timestamps: np.ndarray | None = None):
        self.iterator, self.clock, self.seconds = iterator, clock, 0.0
        self.timestamps = timestamps

    def __iter__(self) -> "TimedStream":
        return self

    def __next__(self) -> tuple[int, np.ndarray]:
        start, start_cpu = time.perf_counter(), time.process_time()
        crash.mark_stage("upsample")
        try:
            item = next(self.iterator)
            self._report(item[0])
            return item
        finally:
            seconds = time.perf_counter() - start
            self.seconds += seconds
            if self.clock is not None:
                self.clock.lend("upsample", seconds, time.process_time() - start_cpu)
            crash.mark_stage(self.clock.current if self.clock is not None else "events")

    def _report(self, t_us: int) -> None:
        if self.clock is None or self.clock.progress is None or self.timestamps is None:
            return
        done = int(np.searchsorted(self.timestamps, t_us, side="right")) - 1  # frame k opens interval k
        self.clock.progress.step(done, len(self.timestamps) - 1, "upsampled intervals")


class Stage(Protocol):
    name: str

    def run(self, value: Any, cfg: Config, rng: np.random.Generator) -> Any:
        """This stage's output from the previous stage's output."""


@dataclass(frozen=True)
class SampleKey:
    """The chain's first input: the (attempt) seed and index that every stage's generator derives from."""

    seed: int
    index: int


@dataclass(frozen=True)
class Simulated:
    spec: SceneSpec
    trajectories: Trajectories

    def first_frames(self, count: int) -> Simulated:
        """The clip's first `count` frames, moving as they do in the whole clip: the camera path spans the
        clip, so a clip made `count` frames long would cover it in fewer, faster frames (benches)."""
        traj, rows = self.trajectories, count + 2  # frames -1..count
        return Simulated(replace(self.spec, num_frames=count), replace(
            traj, object_poses=traj.object_poses[:, :rows], camera_poses=traj.camera_poses[:rows]))


@dataclass(frozen=True)
class EventsWritten:
    num_events: int
    contrast_threshold_pos: float
    contrast_threshold_neg: float


class Scene:
    name = "scene"

    def run(self, key: SampleKey, cfg: Config, rng: np.random.Generator) -> SceneSpec:
        from eventkubric.scene import sample_scene

        return sample_scene(cfg, key.seed, key.index, rng)


class Simulate:
    name = "simulate"

    def run(self, spec: SceneSpec, cfg: Config, rng: np.random.Generator) -> Simulated:
        from eventkubric.scene import simulate

        trajectories = simulate(spec, cfg, rng)
        return Simulated(dataclasses.replace(spec, camera=trajectories.camera), trajectories)


class Render:
    """Writes frames/, camera/, objects/ into `h5`; passes on its frames group, keeps the phase timings.

    `options` go to `render_sample` (previews, beauty- or data-only renders, another Cycles seed); with
    `progress`, each rendered frame is reported to it."""

    name = "render"

    def __init__(self, h5: h5py.File, threads: int = 0, progress: SampleProgress | None = None, **options: Any):
        self.h5, self.threads, self.progress, self.options = h5, threads, progress, options
        self.timings: dict[str, Any] = {}

    def run(self, scene: Simulated, cfg: Config, rng: np.random.Generator) -> h5py.Group:
        from eventkubric.render import render_sample
        from eventkubric.render.stage import sampling_seed

        options = {"cycles_seed": sampling_seed(rng), **self.options}
        if self.progress is not None:
            progress, total = self.progress, scene.spec.num_frames
            options["on_frame"] = lambda done: progress.step(done, total, "frames")
        self.timings = render_sample(scene.spec, scene.trajectories, cfg, self.h5, threads=self.threads,
                                     **options)
        return self.h5[FRAMES]


class Upsample:
    """Passes on the lazy (t_us, linear radiance) stream; the event stage pulls it, `clock` times it.

    With `h5`, the stream's motion record (`MotionTally.attrs`) is written into its attrs when it ends;
    `lanes`: intervals interpolated at once (`upsample_frames`; the bytes do not depend on it)."""

    name = "upsample"

    def __init__(self, clock: StageClock | None = None, h5: h5py.File | None = None, lanes: int = 1):
        self.clock, self.h5, self.lanes = clock, h5, lanes

    def run(self, frames: Mapping[str, Any], cfg: Config, rng: np.random.Generator) -> TimedStream:
        from eventkubric.upsample.stream import read_timestamps

        return TimedStream(self._recorded(frames, cfg), self.clock, read_timestamps(frames))

    def _recorded(self, frames: Mapping[str, Any], cfg: Config) -> Iterator[tuple[int, np.ndarray]]:
        from eventkubric.upsample import upsample_frames
        from eventkubric.upsample.schedule import MotionTally

        tally = None if self.h5 is None else MotionTally(cfg.upsample.max_motion_px)
        yield from upsample_frames(frames, cfg, tally, self.lanes)
        if tally is not None:
            self.h5.attrs.update(tally.attrs())


class Events:
    """Writes events/ into `h5` with the sample's contrast thresholds, simulated on `device`."""

    name = "events"

    def __init__(self, h5: h5py.File, device: str = "auto"):
        self.h5, self.device = h5, device  # the stream carries no file: it may come from anywhere

    def run(self, stream: Iterable[tuple[int, np.ndarray]], cfg: Config,
            rng: np.random.Generator) -> EventsWritten:
        from eventkubric.events import sample_thresholds, write_events

        c_pos, c_neg = sample_thresholds(rng, cfg.events)
        count = write_events(stream, self.h5, cfg.events, c_pos, c_neg, rng, self.device)
        return EventsWritten(int(count), float(c_pos), float(c_neg))


class Tracks:
    """Writes tracks/ beside the rendered frames (their file holds camera/ and objects/ too); passes the
    frames on."""

    name = "tracks"

    def run(self, frames: h5py.Group, cfg: Config, rng: np.random.Generator) -> h5py.Group:
        from eventkubric.tracks import compute_tracks, write_tracks

        write_tracks(frames.file, compute_tracks(frames.file, cfg.tracks, rng), cfg.output.compression_level)
        return frames


class Pack:
    """Copies the kept annotations of `h5` into `target` with the sample's attrs; passes on `target`."""

    name = "pack"

    def __init__(self, h5: h5py.File, target: Path, attrs: dict[str, Any]):
        self.h5, self.target, self.attrs = h5, target, attrs

    def run(self, events: EventsWritten, cfg: Config, rng: np.random.Generator) -> Path:
        from eventkubric.dataset.pack import pack

        drop = [annotation_key(name) for name in ANNOTATIONS if name not in cfg.output.annotations]
        pack(self.h5, self.target, drop, {ATTR.eventkubric_version: __version__,
                                          **self.attrs, ATTR.num_events: events.num_events,
                                          ATTR.contrast_threshold_pos: events.contrast_threshold_pos,
                                          ATTR.contrast_threshold_neg: events.contrast_threshold_neg},
             cfg.output.compression_level)
        return self.target


def sample_attrs(key: SampleKey, cfg: Config, attempt: int, split: str, settings: str) -> dict[str, Any]:
    """The sample's own attrs that `Pack` writes beside the stages' (`settings`: the config attr's JSON)."""
    return {ATTR.index: key.index, ATTR.seed: key.seed, ATTR.dataset_seed: cfg.dataset.seed,
            ATTR.attempt: attempt, ATTR.split: split, ATTR.config: settings}


def scene_to_render(h5: h5py.File, threads: int = 0, progress: SampleProgress | None = None,
                    **render_options: Any) -> list[Stage]:
    """Stages 1-3 into `h5` (gen, `eventkubric render`, the benches' renders)."""
    return [Scene(), Simulate(), Render(h5, threads, progress, **render_options)]


def tracks_to_pack(h5: h5py.File, target: Path, attrs: dict[str, Any], events_device: str = "auto",
                   clock: StageClock | None = None, cores: int = 1) -> list[Stage]:
    """Stages 4-7 on the rendered frames of `h5`; `attrs` are the sample's own (index, seed, ...); `cores`:
    the worker's share, which the upsampler fills with as many intervals at once."""
    return [Tracks(), Upsample(clock, h5, max(1, cores)), Events(h5, events_device), Pack(h5, target, attrs)]


def run_chain(stages: Iterable[Stage], value: Any, cfg: Config, key: SampleKey,
              clock: StageClock | None = None) -> Any:
    """Each stage on the previous one's output, with its own generator; `clock` times and marks each."""
    clock = StageClock() if clock is None else clock
    for stage in stages:
        clock.enter(stage.name)
        value = stage.run(value, cfg, generator(stage.name, key.seed, key.index))
    clock.enter("")
    return value
