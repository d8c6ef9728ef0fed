"""Typed tracker configuration (model, losses, training, evaluation) read from `pipelines/train_*.toml`
(package data as `config/presets/`).

Loading reuses `eventkubric.config.loader.merge_into`, so an unknown key or a wrong type fails with one line
naming the dotted key, exactly as for the pipeline presets.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any

from eventkubric.config.devices import DEVICES
from eventkubric.config.loader import (Sections, check_choice, check_non_negative, check_positive, fail, merge_into,
                                       nested_override, read_toml)
from eventkubric.config.settings import PRESETS
from eventkubric.errors import ConfigError


def _positive(key: str, obj: Any, *names: str) -> None:
    for name in names:
        check_positive(f"{key}.{name}", getattr(obj, name))


MODEL_VARIANTS = ("etap_style", "etap")
ENCODER_KINDS = ("local", "wide")  # tracker/encoder.py
CORRELATIONS = ("cosine", "dot")  # tracker/feature_sampling.py
CHAINS = ("softmax", "lk", "both")  # tracker/model.py's chained start (lk: tracker/alignment.py)
ALIGN_SOURCES = ("features", "input")  # what the chained start's Lucas-Kanade aligns (tracker/alignment.py)


@dataclass
class ModelConfig:
    """Network size; the defaults are the paper-size model (~45 M parameters).

    `variant` "etap_style" is this project's tracker (model.py, every size key below applies); "etap" is
    the published ETAP model (etap_model.py, fixed widths: only in_channels, num_virtual_tracks, window,
    train_iterations and eval_iterations apply, and windows move by window / 2 as in ETAP).
    """

    variant: str = "etap_style"
    in_channels: int = 10
    encoder: str = "local"  # "local": bounded receptive field, per-pixel norms; "wide": the earlier encoder
    correlation: str = "cosine"  # "cosine": blind to feature magnitude; "dot": the earlier raw dot product
    match_temperature: float = 0.1  # softmax temperature of the correlation's peaks and of L_match
    feature_stride: int = 4  # input pixels per feature cell (1, 2 or 4; the etap variant's is always 4)
    encoder_width: int = 64  # channels of the first encoder stage (doubles per stage, three stages)
    feature_dim: int = 128
    pyramid_levels: int = 4
    corr_radius: int = 3  # 7x7 neighbourhood
    hidden_dim: int = 384
    num_heads: int = 8
    num_blocks: int = 6  # each block: one time-attention and one point-attention layer
    mlp_ratio: float = 4.0
    num_virtual_tracks: int = 64
    displacement_frequencies: int = 10
    window: int = 8
    stride: int = 4
    train_iterations: int = 4
    eval_iterations: int = 6
    chain: str = "softmax"  # the chained start: "softmax" (correlation's mean offset), "lk" (alignment.py) or "both"
    align_on: str = "features"  # the "lk"/"both" start aligns the learned features, or the input's event image
    iteration_peak: bool = True  # each update moves a point by the correlation's expected offset plus the delta
    trajectory_degree: int = 0  # > 0: each window's estimates fitted by a polynomial in time (trajectory.py)

    def check(self, key: str) -> None:
        _positive(key, self, "match_temperature", "in_channels", "encoder_width", "feature_dim", "pyramid_levels", "hidden_dim",
                  "num_heads", "num_blocks", "mlp_ratio", "num_virtual_tracks", "displacement_frequencies",
                  "window", "stride", "train_iterations", "eval_iterations")
        if self.corr_radius < 0:
            fail(f"{key}.corr_radius", f"must be >= 0, got {self.corr_radius}")
        if not 0 <= self.trajectory_degree < self.window:
            fail(f"{key}.trajectory_degree", f"must be in [0, window), got {self.trajectory_degree}")
        if self.hidden_dim % self.num_heads:
            fail(f"{key}.hidden_dim", f"{self.hidden_dim} is not divisible by num_heads={self.num_heads}")
        check_choice(f"{key}.variant", self.variant, MODEL_VARIANTS)
        check_choice(f"{key}.encoder", self.encoder, ENCODER_KINDS)
        check_choice(f"{key}.correlation", self.correlation, CORRELATIONS)
        check_choice(f"{key}.chain", self.chain, CHAINS)
        check_choice(f"{key}.align_on", self.align_on, ALIGN_SOURCES)
        check_choice(f"{key}.feature_stride", self.feature_stride, (1, 2, 4))
        if self.encoder == "wide" and self.feature_stride != 4:
            fail(f"{key}.feature_stride", "the wide encoder has stride 4: set it to 4 or use encoder = \"local\"")
        if self.variant == "etap" and self.stride * 2 != self.window:
            fail(f"{key}.stride", f"the etap variant moves windows by half their length: set it to "
                 f"{self.window // 2} (window {self.window})")
        if not self.stride <= self.window:
            fail(f"{key}.stride", f"must be <= window ({self.window}) so consecutive windows overlap or touch")


@dataclass
class LossConfig:
    """Weights of L = w_tp L_tp + w_vis L_vis + w_fa L_fa + w_m L_match; L_fa starts after `fa_start_step`
    steps. L_match (losses.matching_loss) teaches the features to match: each query's descriptor against
    the features around its true position at every visible step, `matching_radius` cells each way, at the
    model's `match_temperature`."""

    track_weight: float = 0.1
    visibility_weight: float = 1.0
    alignment_weight: float = 0.1
    iteration_gamma: float = 0.8
    fa_start_step: int = 0
    matching_weight: float = 0.0
    matching_radius: int = 2

    def check(self, key: str) -> None:
        check_non_negative(key, self, "track_weight", "visibility_weight", "alignment_weight", "fa_start_step",
                           "matching_weight")
        check_positive(f"{key}.matching_radius", self.matching_radius)

        if not 0 < self.iteration_gamma <= 1:
            fail(f"{key}.iteration_gamma", f"must be in (0, 1], got {self.iteration_gamma}")


@dataclass
class TrainConfig:
    """Optimiser, schedule and bookkeeping (AdamW + one-cycle as in the paper)."""

    steps: int = 200_000
    batch_size: int = 1
    lr: float = 5e-4
    weight_decay: float = 1e-4
    pct_start: float = 0.05
    grad_clip: float = 1.0
    seed: int = 0
    num_workers: int = 2
    checkpoint_every: int = 1000
    log_every: int = 10
    split: str = "train"
    device: str = "auto"  # auto | cpu | cuda (eventkubric.config.devices)
    init_from: str = ""  # weights to start from: a published ETAP state dict or an eventkubric checkpoint
    # the batch `lr` is stated for; > 0 scales it linearly to batch_size x processes (0: lr as given)
    lr_batch: int = 0

    def check(self, key: str) -> None:
        _positive(key, self, "steps", "batch_size", "lr", "grad_clip", "checkpoint_every", "log_every")
        if self.weight_decay < 0:
            fail(f"{key}.weight_decay", "must be >= 0")
        if not 0 < self.pct_start < 1:
            fail(f"{key}.pct_start", f"must be in (0, 1), got {self.pct_start}")
        if self.lr_batch < 0:
            fail(f"{key}.lr_batch", f"must be >= 0, got {self.lr_batch}")
        if self.seed < 0 or self.num_workers < 0:
            fail(f"{key}.seed", "seed and num_workers must be >= 0")
        check_choice(f"{key}.device", self.device, DEVICES)


@dataclass
class DataConfig:
    """Keyword arguments handed to `eventkubric.loader.EventKubricDataset` (empty: the loader's defaults)."""

    twins: bool = True  # ask the loader for time-inverted rotated twins (with_twin; needed by L_fa)
    options: dict = field(default_factory=dict)

    def check(self, key: str) -> None:
        if not isinstance(self.options, dict):
            fail(f"{key}.options", "must be a table of loader keyword arguments")


@dataclass
class TrackerConfig(Sections):
    """Everything `eventkubric train` needs; stored inside every checkpoint."""

    name: str = "train_etap"
    model: ModelConfig = field(default_factory=ModelConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    data: DataConfig = field(default_factory=DataConfig)



def tracker_config_path(name_or_path: str | Path) -> Path | Traversable:
    """A packaged `train_*` config by name (e.g. 'train_tiny' or 'tiny') or a path to a TOML file."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return path
    stem = str(name_or_path)
    stem = stem if stem.startswith("train_") else f"train_{stem}"
    return PRESETS / f"{stem}.toml"


def load_tracker_config(name_or_path: str | Path = "train_etap", overrides: list[str] | tuple[str, ...] = ()
                        ) -> TrackerConfig:
    """Defaults, then the TOML file, then `key=value` overrides; validated at the end."""
    path = tracker_config_path(name_or_path)
    if not path.is_file():
        raise ConfigError(f"tracker config '{name_or_path}' does not exist; pass train_tiny, train_etap "
                          "or your own TOML file")
    cfg = TrackerConfig(name=Path(path.name).stem)
    merge_into(cfg, read_toml(path, "tracker config"))
    for text in overrides:
        merge_into(cfg, nested_override(text))
    cfg.check()
    return cfg


def tracker_config_from_dict(data: dict[str, Any]) -> TrackerConfig:
    """Rebuild the config stored in a checkpoint."""
    cfg = TrackerConfig()
    merge_into(cfg, data)
    cfg.check()
    return cfg
