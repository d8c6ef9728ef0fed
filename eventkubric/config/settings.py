"""Typed pipeline configuration: dataclasses filled from TOML presets, a user file and `--set` overrides.

Every key is checked on load (unknown key, wrong type, impossible value) and rejected with one line naming
the dotted key and the fix, so a typo never silently falls back to a default.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from dataclasses import dataclass, field
from importlib.resources import files
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any

from eventkubric.config.devices import DEVICES
from eventkubric.config.events import EventsConfig, sensor_layer
from eventkubric.config.limits import check_limits
from eventkubric.config.loader import (Sections, add_set_argument, check_choice, check_non_negative, check_positive,
                                       check_range, fail, merge_into, nested_override, read_toml)
from eventkubric.config.runtime import Runtime, split_runtime
from eventkubric.contract.schema import ANNOTATIONS, PROFILES
from eventkubric.errors import ConfigError

# Package data, so `--preset NAME` works from any folder and in an installed wheel.
PRESETS: Traversable = files("eventkubric.config") / "presets"

Range = tuple[float, float]
IntRange = tuple[int, int]
Vec3 = tuple[float, float, float]
DENOISE_PREFILTERS = ("accurate", "fast", "none")
DENOISE_QUALITIES = ("high", "balanced", "fast")
ENVIRONMENTS = ("procedural", "hdri")
INTERPOLATORS = ("exact", "rife", "flow", "linear")  # upsample.registry maps each to its class
RIFE_MODES = ("midpoint", "per_frame")
# how midpoint mode weights its two warped frames: by the network's visibility mask carried to each t
# (Super SloMo), or by time alone; docs/upsample.md, "Where in the interval"
RIFE_BLENDS = ("visibility", "time")
RIFE_SCALES = (0.25, 0.5, 1.0, 2.0, 4.0)  # pyramid scales the HDv3 flow network is run at


def _check_box(key: str, low: Vec3, high: Vec3) -> None:
    for axis, (a, b) in enumerate(zip(low, high)):
        if a > b:
            fail(key, f"min corner exceeds max corner on axis {'xyz'[axis]} ({a} > {b})")


@dataclass
class RenderConfig:
    """Stage 3: image geometry, timing and Cycles quality."""

    width: int = 512
    height: int = 512
    num_frames: int = 96
    fps: float = 48.0
    samples: int = 64
    denoise: bool = True
    device: str = "auto"  # auto | cpu | cuda (eventkubric.config.devices)
    # Cycles' cost levers of the beauty render (docs/render.md has what each buys and costs)
    adaptive_threshold: float = 0.0  # noise level at which a pixel stops sampling; 0: adaptive sampling off
    adaptive_min_samples: int = 0  # samples before the adaptive test; 0: Cycles' automatic choice
    max_bounces: int = 12  # Blender's default light path lengths, which Kubric keeps
    diffuse_bounces: int = 4
    glossy_bounces: int = 4
    transmission_bounces: int = 12
    transparent_bounces: int = 8
    denoise_prefilter: str = "accurate"  # OIDN's cleaning of its albedo/normal guides: accurate | fast | none
    denoise_quality: str = "high"  # OIDN's network size: high | balanced | fast
    # an HDRI's compact bright spots (a sun, lamps) lit by sun lamps instead of their few texels
    # (render/hdri_sun.py), which lets fewer samples converge on a sunlit floor (docs/render.md); off: as
    # before the option existed
    hdri_sun_lamp: bool = False

    def check(self, key: str) -> None:
        for name in ("width", "height", "num_frames", "fps", "samples"):
            check_positive(f"{key}.{name}", getattr(self, name))
        if self.num_frames < 2:
            fail(f"{key}.num_frames", f"need at least 2 frames, got {self.num_frames}")
        check_choice(f"{key}.device", self.device, DEVICES)
        check_non_negative(key, self, "adaptive_threshold", "adaptive_min_samples", "max_bounces",
                           "diffuse_bounces", "glossy_bounces", "transmission_bounces", "transparent_bounces")
        check_choice(f"{key}.denoise_prefilter", self.denoise_prefilter, DENOISE_PREFILTERS)
        check_choice(f"{key}.denoise_quality", self.denoise_quality, DENOISE_QUALITIES)


@dataclass
class CameraConfig:
    """Camera intrinsics and motion (Kubric MOVi-F values; the clearance and turn rate are ours, docs/scene.md)."""

    focal_mm: float = 35.0
    sensor_width_mm: float = 32.0
    shell_radius: Range = (8.0, 12.0)
    min_height: float = 0.1
    linear_probability: float = 0.6
    max_linear_move: float = 4.0
    pan_start_radius: float = 4.0
    pan_through_radius: float = 1.0
    pan_extend: Range = (0.0, 0.5)
    # ours, not MOVi-F's (0 turns it off): redraw a path that comes nearer than this (m) to an object
    min_clearance: float = 0.5
    # ours too (0, MOVi-F's, turns it off; the paper preset sets it): redraw a path whose view turns faster
    # than this (deg/s, roll included; per second, so a short clip of the same path turns faster)
    max_turn_rate: float = 0.0
    clearance_tries: int = 100  # redraws for the clearance, and for the turn rate

    def check(self, key: str) -> None:
        check_positive(f"{key}.focal_mm", self.focal_mm)
        check_positive(f"{key}.sensor_width_mm", self.sensor_width_mm)
        check_range(f"{key}.shell_radius", self.shell_radius, low=0.0)
        check_positive(f"{key}.shell_radius", self.shell_radius[0])
        check_range(f"{key}.pan_extend", self.pan_extend, low=0.0)
        if not 0.0 <= self.linear_probability <= 1.0:
            fail(f"{key}.linear_probability", f"must be in [0, 1], got {self.linear_probability}")
        if self.max_linear_move < 0:
            fail(f"{key}.max_linear_move", "must be >= 0")
        check_non_negative(key, self, "min_clearance", "max_turn_rate", "clearance_tries")


@dataclass
class SceneConfig:
    """Stage 1: what is in the scene and where it starts."""

    static_objects: IntRange = (10, 20)
    dynamic_objects: IntRange = (1, 3)
    object_scale: Range = (0.75, 3.0)
    static_spawn_min: Vec3 = (-7.0, -7.0, 0.0)
    static_spawn_max: Vec3 = (7.0, 7.0, 10.0)
    dynamic_spawn_min: Vec3 = (-5.0, -5.0, 1.0)
    dynamic_spawn_max: Vec3 = (5.0, 5.0, 5.0)
    dynamic_velocity_min: Vec3 = (-4.0, -4.0, 0.0)
    dynamic_velocity_max: Vec3 = (4.0, 4.0, 0.0)
    asset_sources: list[str] = field(default_factory=lambda: ["primitives", "pybullet"])
    user_asset_dirs: list[str] = field(default_factory=list)
    asset_textures: bool = True  # render assets with their own textures/colours (else procedural for all)
    environment: str = "procedural"  # procedural | hdri
    hdri_dirs: list[str] = field(default_factory=list)
    spawn_tries: int = 100
    camera: CameraConfig = field(default_factory=CameraConfig)

    def check(self, key: str) -> None:
        check_range(f"{key}.static_objects", self.static_objects, low=0)
        check_range(f"{key}.dynamic_objects", self.dynamic_objects, low=0)
        if self.static_objects[1] + self.dynamic_objects[1] == 0:
            fail(f"{key}.static_objects", "zero objects in every scene; allow at least one object")
        check_range(f"{key}.object_scale", self.object_scale)
        check_positive(f"{key}.object_scale", self.object_scale[0])
        _check_box(f"{key}.static_spawn_min", self.static_spawn_min, self.static_spawn_max)
        _check_box(f"{key}.dynamic_spawn_min", self.dynamic_spawn_min, self.dynamic_spawn_max)
        _check_box(f"{key}.dynamic_velocity_min", self.dynamic_velocity_min, self.dynamic_velocity_max)
        known = {"primitives", "pybullet", "user"}
        for source in self.asset_sources:
            if source not in known:
                fail(f"{key}.asset_sources", f"unknown source '{source}'; use {sorted(known)}")
        if not self.asset_sources:
            fail(f"{key}.asset_sources", "empty; list at least one of primitives, pybullet, user")
        if "user" in self.asset_sources and not self.user_asset_dirs:
            fail(f"{key}.user_asset_dirs", "source 'user' needs at least one folder of OBJ/GLB/PLY meshes")
        check_choice(f"{key}.environment", self.environment, ENVIRONMENTS)
        check_positive(f"{key}.spawn_tries", self.spawn_tries)
        self.camera.check(f"{key}.camera")


@dataclass
class PhysicsConfig:
    """Stage 2: PyBullet stepping and contact parameters (Kubric MOVi-F values)."""

    step_hz: float = 240.0  # fixed for every render.fps; frame poses are interpolated between steps
    gravity: float = -10.0
    settle_seconds: float = 2.0  # at least this long (Kubric's fixed settle) ...
    settle_max_seconds: float = 8.0  # ... then on until every static object is slower than rest_speed
    rest_speed: float = 0.02  # m/s
    floor_friction: float = 0.3
    floor_restitution: float = 0.5
    settle_friction: float = 1.0
    settle_restitution: float = 0.0
    object_friction: float = 0.5
    object_restitution: float = 0.5
    max_speed: float = 50.0  # m/s; faster means the simulation exploded and the sample is retried

    def check(self, key: str) -> None:
        check_positive(f"{key}.step_hz", self.step_hz)
        check_positive(f"{key}.max_speed", self.max_speed)
        if self.settle_seconds < 0:
            fail(f"{key}.settle_seconds", "must be >= 0")
        if self.settle_max_seconds < self.settle_seconds:
            fail(f"{key}.settle_max_seconds", f"must be >= settle_seconds ({self.settle_seconds}), "
                  f"got {self.settle_max_seconds}")
        if self.rest_speed < 0:
            fail(f"{key}.rest_speed", "must be >= 0 (0 settles for exactly settle_seconds)")


@dataclass
class UpsampleConfig:
    """Stage 5: adaptive temporal upsampling."""

    interpolator: str = "exact"  # exact | rife | flow | linear (`bench fidelity`: docs/upsample.md)
    max_motion_px: float = 1.0
    max_subframes: int = 64
    device: str = "auto"
    batch_size: int = 4
    rife_scale: float = 1.0  # RIFE flow-pyramid scale: 1 as trained, 2 finer (small images), 0.5 coarser
    rife_mode: str = "midpoint"  # midpoint: one network pass per interval | per_frame: one per frame
    rife_blend: str = "visibility"  # midpoint mode's weights of its two warped frames (RIFE_BLENDS)
    threads: int = 1  # torch threads of the interpolator, fixed: its output depends on the count

    def check(self, key: str) -> None:
        check_choice(f"{key}.rife_mode", self.rife_mode, RIFE_MODES)
        check_choice(f"{key}.rife_blend", self.rife_blend, RIFE_BLENDS)
        check_choice(f"{key}.rife_scale", self.rife_scale, RIFE_SCALES)
        check_choice(f"{key}.interpolator", self.interpolator, INTERPOLATORS)
        check_positive(f"{key}.max_motion_px", self.max_motion_px)
        check_positive(f"{key}.max_subframes", self.max_subframes)
        check_positive(f"{key}.batch_size", self.batch_size)
        check_positive(f"{key}.threads", self.threads)
        check_choice(f"{key}.device", self.device, DEVICES)


@dataclass
class TracksConfig:
    """Stage 4: query sampling and visibility tests."""

    num_tracks: int = 2048
    grid_stride: int = 4
    segment_cap: float = 0.1
    depth_tolerance: float = 0.99
    segment_radius: int = 1

    def check(self, key: str) -> None:
        check_positive(f"{key}.num_tracks", self.num_tracks)
        check_positive(f"{key}.grid_stride", self.grid_stride)
        if not 0.0 < self.segment_cap <= 1.0:
            fail(f"{key}.segment_cap", f"must be in (0, 1], got {self.segment_cap}")
        if not 0.0 < self.depth_tolerance <= 1.0:
            fail(f"{key}.depth_tolerance", f"must be in (0, 1], got {self.depth_tolerance}")
        if self.segment_radius < 0:
            fail(f"{key}.segment_radius", "must be >= 0")


@dataclass
class OutputConfig:
    """Stage 7: what the sample file keeps and how hard it is compressed.

    `annotations` names frames/* passes or profiles (contract.schema.PROFILES, e.g. ["tracker"]: none of
    them), which `check` expands, so the config recorded in a sample lists the passes it holds."""

    annotations: list[str] = field(default_factory=lambda: list(ANNOTATIONS))
    compression_level: int = 5

    def check(self, key: str) -> None:
        self.annotations = [n for name in self.annotations for n in PROFILES.get(name, (name,))]
        for name in self.annotations:
            if name not in ANNOTATIONS:
                fail(f"{key}.annotations", f"unknown annotation '{name}'; choose from {list(ANNOTATIONS)} "
                                           f"or a profile {list(PROFILES)}")
        if not 0 <= self.compression_level <= 9:
            fail(f"{key}.compression_level", f"must be in 0..9, got {self.compression_level}")


@dataclass
class DatasetConfig:
    """Dataset-level settings: seed, splits and retries."""

    seed: int = 0
    split_fractions: Vec3 = (0.8, 0.15, 0.05)
    max_retries: int = 2

    def check(self, key: str) -> None:
        if self.seed < 0:
            fail(f"{key}.seed", f"must be >= 0, got {self.seed}")
        if any(f < 0 for f in self.split_fractions) or abs(sum(self.split_fractions) - 1.0) > 1e-6:
            fail(f"{key}.split_fractions", "need three non-negative fractions (train, val, test) summing to 1")
        if self.max_retries < 0:
            fail(f"{key}.max_retries", "must be >= 0")


@dataclass
class Config(Sections):
    """The whole pipeline configuration; `name` records which preset or file it came from."""

    name: str = "default"
    render: RenderConfig = field(default_factory=RenderConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    upsample: UpsampleConfig = field(default_factory=UpsampleConfig)
    events: EventsConfig = field(default_factory=EventsConfig)
    tracks: TracksConfig = field(default_factory=TracksConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    dataset: DatasetConfig = field(default_factory=DatasetConfig)

    def check(self, key: str = "") -> None:
        super().check(key)
        check_limits(self)

    def to_dict(self) -> dict[str, Any]:
        """Every setting that can change a sample's bytes (runtime settings live in `Runtime`)."""
        return super().to_dict()

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)


def preset_names() -> list[str]:
    """Pipeline presets; `train_*.toml` files beside them configure the tracker instead."""
    stems = (p.name.removesuffix(".toml") for p in PRESETS.iterdir() if p.name.endswith(".toml"))
    return sorted(s for s in stems if not s.startswith("train_"))


def preset_path(name: str) -> Traversable:
    if name not in preset_names():
        raise ConfigError(f"unknown preset '{name}'; choose one of {preset_names()}")
    return PRESETS / f"{name}.toml"


def _apply(cfg: Config, runtime: Runtime, data: dict[str, Any]) -> None:
    config_part, runtime_part = split_runtime(data)
    merge_into(cfg, config_part)
    merge_into(runtime, runtime_part)


def load_settings(preset: str | None = None, config_file: str | Path | None = None,
                  overrides: list[str] | tuple[str, ...] = ()) -> tuple[Config, Runtime]:
    """Defaults, then a preset or a file (not both), then `--set` overrides, each split into the dataset's
    Config and the run's Runtime; both validated at the end."""
    if preset is not None and config_file is not None:
        raise ConfigError("give either --preset or --config, not both")
    cfg, runtime = Config(), Runtime()
    if config_file is None:
        preset = preset or "eventkubric"
    source = preset_path(preset) if preset is not None else Path(config_file)
    cfg.name = preset if preset is not None else Path(config_file).stem
    layers = [read_toml(source), *(nested_override(text) for text in overrides)]
    for layer in [sensor_layer(layers), *layers]:
        _apply(cfg, runtime, layer)
    cfg.check()
    runtime.check()
    return cfg, runtime


def load_config(preset: str | None = None, config_file: str | Path | None = None,
                overrides: list[str] | tuple[str, ...] = ()) -> Config:
    """The dataset's Config alone, for callers that run no stage on a machine's resources; a runtime
    setting given here would be dropped, so it is refused."""
    cfg, runtime = load_settings(preset, config_file, overrides)
    if runtime != Runtime():
        raise ConfigError(f"runtime settings {dataclasses.asdict(runtime)} have no effect here; "
                          "this command reads only the dataset config")
    return cfg


def settings_from_dict(data: dict[str, Any]) -> tuple[Config, Runtime]:
    """Config and Runtime from the settings a sample records in its `config` attr (`with_runtime`)."""
    cfg, runtime = Config(), Runtime()
    _apply(cfg, runtime, sensor_layer([data]))
    _apply(cfg, runtime, data)
    cfg.check()
    runtime.check()
    return cfg, runtime


def config_from_dict(data: dict[str, Any]) -> Config:
    """Rebuild a Config from `Config.to_dict()` output."""
    cfg = Config()
    merge_into(cfg, sensor_layer([data]))
    merge_into(cfg, data)
    cfg.check()
    return cfg


def add_config_arguments(parser: argparse.ArgumentParser, default_preset: str | None = None) -> None:
    """The shared `--preset/--config/--set` flags of every command that runs the pipeline."""
    group = parser.add_argument_group("configuration")
    group.add_argument("--preset", default=None,
                       help=f"one of {preset_names()} (default: {default_preset or 'eventkubric'})")
    group.add_argument("--config", default=None, help="a TOML file instead of a preset")
    add_set_argument(group, "render.width=64")
    parser.set_defaults(default_preset=default_preset)


def settings_from_args(args: argparse.Namespace) -> tuple[Config, Runtime]:
    preset = args.preset
    if preset is None and args.config is None:
        preset = getattr(args, "default_preset", None)
    return load_settings(preset=preset, config_file=args.config, overrides=args.overrides)

