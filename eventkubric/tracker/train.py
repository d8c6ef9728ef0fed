"""The training loop: AdamW + one-cycle, gradient clipping, exact resume, CSV loss log, progress bar.

`model.variant` picks the tracker (variants.py); `train.init_from` starts from given weights, e.g. a
published ETAP state dict to fine-tune. A run folder holds `config.json`, `losses.csv` and `checkpoints/last.pt`. Training in a folder that
already has a checkpoint resumes it: model, optimiser, schedule, RNG states and the position inside the
epoch are restored, so the resumed run produces the same losses as an uninterrupted one.
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import torch
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader, Dataset
from tqdm import tqdm

from eventkubric.atomic import remove_stale_partials
from eventkubric.errors import ConfigError, InputError
from eventkubric.loader.compact import expand_batch
from eventkubric.tracker import distributed
from eventkubric.tracker.checkpoint import load_checkpoint, restore_rng, rng_state, save_checkpoint
from eventkubric.tracker.config import TrackerConfig, tracker_config_from_dict
from eventkubric.tracker.objective import TrainingObjective
from eventkubric.tracker.sampler import ResumableSampler
from eventkubric.tracker.variants import build_tracker, load_initial_weights

LOSS_NAMES = ["total", "track", "visibility", "alignment", "matching"]  # TrainingObjective's outputs
LOG_COLUMNS = ["step", "epoch", "lr", *LOSS_NAMES, "seconds"]


def to_device(batch, device: torch.device):
    if isinstance(batch, dict):
        return {key: to_device(value, device) for key, value in batch.items()}
    return batch.to(device, non_blocking=True) if isinstance(batch, torch.Tensor) else batch


def device_batch(batch: dict, device: torch.device, dataset: Dataset) -> dict:
    """The batch on the device, compact (integer-count) items normalised there as the dataset would."""
    return expand_batch(to_device(batch, device), getattr(dataset, "normalize", "none"))


def _worker_threads(_: int) -> None:
    """Loader workers decode events; one thread each keeps them from oversubscribing the cores."""
    torch.set_num_threads(1)


def peak_lr(cfg: TrackerConfig, world_size: int = 1) -> float:
    """`train.lr`, scaled linearly from `train.lr_batch` to this run's global batch when lr_batch is set.

    The recipe's lr 5e-4 is that of CoTracker's public train.py (ETAP's model is CoTracker's), one video
    per GPU on 4 nodes; applied unscaled to a batch of 1 it makes ETAP's model diverge within a few steps
    (docs/tracker.md, "Training the published model").
    """
    if not cfg.train.lr_batch:
        return cfg.train.lr
    return cfg.train.lr * cfg.train.batch_size * world_size / cfg.train.lr_batch


def build_optimiser(model: torch.nn.Module, cfg: TrackerConfig, world_size: int = 1):
    lr = peak_lr(cfg, world_size)
    optimiser = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=cfg.train.weight_decay)
    schedule = torch.optim.lr_scheduler.OneCycleLR(optimiser, max_lr=lr, total_steps=cfg.train.steps,
                                                   pct_start=cfg.train.pct_start, anneal_strategy="cos")
    return optimiser, schedule


class RunLog:
    """losses.csv, truncated to the checkpoint's step on resume so no row appears twice."""

    def __init__(self, path: Path, resume_step: int) -> None:
        self.path = path
        rows = []
        if resume_step > 0 and path.is_file():
            with open(path, newline="") as handle:
                rows = [r for r in csv.DictReader(handle) if int(r["step"]) <= resume_step]
        with open(path, "w", newline="") as handle:
            writer = csv.DictWriter(handle, LOG_COLUMNS)
            writer.writeheader()
            writer.writerows(rows)

    def append(self, row: dict) -> None:
        with open(self.path, "a", newline="") as handle:
            csv.DictWriter(handle, LOG_COLUMNS).writerow(row)


def _resume_state(run_dir: Path, cfg: TrackerConfig) -> dict | None:
    path = run_dir / "checkpoints" / "last.pt"
    if not path.is_file():
        return None
    state = load_checkpoint(path)
    if tracker_config_from_dict(state["config"]).to_dict() != cfg.to_dict():  # keys added since: defaults
        raise ConfigError(f"'{run_dir}' holds a run trained with a different config; pass a new --out "
                          "folder or the same config to resume it")
    return state


def train(cfg: TrackerConfig, dataset: Dataset, run_dir: str | Path, stop_after: int | None = None,
          progress: bool = True) -> dict:
    """Train until `cfg.train.steps` (or `stop_after`, for a planned interruption); returns a summary."""
    run_dir = Path(run_dir)
    ctx = distributed.setup(cfg.train.device)
    per_rank = len(dataset) // ctx.world_size
    if per_rank < cfg.train.batch_size:
        raise InputError(f"the dataset has {len(dataset)} items, fewer than batch_size "
                         f"{cfg.train.batch_size} x {ctx.world_size} process(es); lower train.batch_size")
    channels = getattr(dataset, "channels", cfg.model.in_channels)
    if channels != cfg.model.in_channels:
        raise ConfigError(f"config key 'model.in_channels': the data has {channels} channels per "
                          f"representation, the model expects {cfg.model.in_channels}; make them equal")
    torch.manual_seed(cfg.train.seed)
    tracker = build_tracker(cfg.model)
    if cfg.train.init_from:  # a resumed run takes its checkpoint's weights below instead
        load_initial_weights(tracker, cfg.train.init_from)
    objective = TrainingObjective(tracker, cfg.loss).to(ctx.device)
    optimiser, schedule = build_optimiser(objective, cfg, ctx.world_size)
    state = _resume_state(run_dir, cfg)
    step, epoch, position = 0, 0, 0
    if state is not None:
        tracker.load_state_dict(state["model"])
        optimiser.load_state_dict(state["optimizer"])
        schedule.load_state_dict(state["scheduler"])
        step, epoch, position = state["step"], state["epoch"], state["position"]
        restore_rng(state["rng"])
    model = DistributedDataParallel(objective) if ctx.world_size > 1 else objective
    if ctx.is_main:
        run_dir.mkdir(parents=True, exist_ok=True)
        remove_stale_partials(run_dir / "checkpoints")  # what a killed run was writing
        (run_dir / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2, sort_keys=True) + "\n")
        log = RunLog(run_dir / "losses.csv", step)
    sampler = ResumableSampler(len(dataset), cfg.train.seed, ctx.rank, ctx.world_size)
    target = cfg.train.steps if stop_after is None else min(stop_after, cfg.train.steps)
    bar = tqdm(total=target, initial=step, desc="train", unit="step", disable=not (progress and ctx.is_main))

    def checkpoint() -> None:
        if ctx.is_main:
            save_checkpoint(run_dir / "checkpoints" / "last.pt", {
                "config": cfg.to_dict(), "model": tracker.state_dict(), "optimizer": optimiser.state_dict(),
                "scheduler": schedule.state_dict(), "step": step, "epoch": epoch, "position": position,
                "rng": rng_state()})
        distributed.barrier()

    model.train()
    started = time.perf_counter()
    while step < target:
        sampler.set_position(epoch, position * cfg.train.batch_size)
        if hasattr(dataset, "set_epoch"):  # the loader draws tracks and augmentations per epoch
            dataset.set_epoch(epoch)
        loader = DataLoader(dataset, batch_size=cfg.train.batch_size, sampler=sampler, drop_last=True,
                            num_workers=cfg.train.num_workers, worker_init_fn=_worker_threads,
                            generator=torch.Generator().manual_seed(cfg.train.seed * 7919 + epoch))
        for batch in loader:
            losses = model(device_batch(batch, ctx.device, dataset), align=step >= cfg.loss.fa_start_step)
            optimiser.zero_grad(set_to_none=True)
            losses["total"].backward()
            torch.nn.utils.clip_grad_norm_(objective.parameters(), cfg.train.grad_clip)
            lr = schedule.get_last_lr()[0]
            optimiser.step()
            schedule.step()
            step, position = step + 1, position + 1
            values = distributed.mean_over_ranks(torch.stack([losses[k].detach() for k in LOSS_NAMES])).tolist()
            if ctx.is_main and (step % cfg.train.log_every == 0 or step == target):
                log.append({"step": step, "epoch": epoch, "lr": f"{lr:.6e}",
                            **{k: f"{v:.8f}" for k, v in zip(LOSS_NAMES, values)},
                            "seconds": f"{time.perf_counter() - started:.3f}"})
            bar.set_postfix(loss=f"{values[0]:.4f}", refresh=False)
            bar.update(1)
            if step % cfg.train.checkpoint_every == 0 or step == target:
                checkpoint()
            if step >= target:
                break
        else:
            epoch, position = epoch + 1, 0
    bar.close()
    summary = {"step": step, "epoch": epoch, "run_dir": str(run_dir), "world_size": ctx.world_size,
               "rank": ctx.rank}
    distributed.teardown()
    return summary


def read_log(run_dir: str | Path) -> list[dict[str, float]]:
    """losses.csv as a list of rows of numbers."""
    with open(Path(run_dir) / "losses.csv", newline="") as handle:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(handle)]
