"""Evaluate a tracker checkpoint on a split: TAP-Vid metrics for the model and a zero-motion baseline.

`eventkubric evaluate --checkpoint RUN/checkpoints/last.pt --data DIR --split test` prints the table and
writes the full metrics as JSON (default: beside the checkpoint, eval_<split>.json).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from eventkubric.devices import DEVICES, torch_device
from eventkubric.errors import InputError
from eventkubric.tracker.checkpoint import load_checkpoint
from eventkubric.tracker.config import tracker_config_from_dict
from eventkubric.tracker.datasets import open_dataset
from eventkubric.tracker.evaluate import evaluate, format_summary
from eventkubric.tracker.model import ETAPTracker


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--checkpoint", required=True, help="a checkpoint written by eventkubric train")
    parser.add_argument("--data", required=True, help="dataset folder, or synthetic:N for moving blobs")
    parser.add_argument("--split", default="test", choices=("train", "val", "test"))
    parser.add_argument("--query-mode", default="first", choices=("first", "strided"))
    parser.add_argument("--batch-size", type=int, default=1)
    parser.add_argument("--device", default="auto", choices=DEVICES)
    parser.add_argument("--out", default=None, help="JSON file for the metrics")


def run(args: argparse.Namespace) -> int:
    if args.batch_size < 1:
        raise InputError(f"--batch-size must be >= 1, got {args.batch_size}")
    state = load_checkpoint(args.checkpoint)
    cfg = tracker_config_from_dict(state["config"])
    model = ETAPTracker(cfg.model)
    model.load_state_dict(state["model"])
    dataset = open_dataset(args.data, args.split, cfg, twins=False)
    device = torch_device(args.device, "--device")
    result = evaluate(model, dataset, args.query_mode, args.batch_size, device)
    result.update({"checkpoint": str(args.checkpoint), "step": state["step"], "split": args.split})
    out = Path(args.out) if args.out else Path(args.checkpoint).with_name(f"eval_{args.split}.json")
    out.write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    print(format_summary(result))
    print(f"metrics written to {out}")
    return 0
