"""`eventkubric bench loader`: items per second of EventKubricDataset, in-process on one core and through
a DataLoader with 2 workers, on a synthetic sample file written to a temporary folder.

Full size: 512x512, 96 frames, 24 tracking steps of 10-channel mixed-density stacks with N_e = 400,000
and enough uniformly scattered events (24 x N_e) that the windows barely overlap, i.e. nearly every event
of the file is read and splatted. quick: 128x128 and N_e = 25,000.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from eventkubric.data.dataset import EventKubricDataset
from eventkubric.data.synthetic import random_sample, write_sample_file
from eventkubric.seeding import stage_rng

TARGET_ITEMS_PER_S_PER_CORE = 2.0


def _one_thread(_worker_id: int = 0) -> None:
    torch.set_num_threads(1)


def _make_root(root: Path, size: int, num_events: int, steps: int, num_items: int) -> int:
    rng = stage_rng(0, 0, "bench-loader")
    events, points, visible = random_sample(rng, num_events * steps, 2048, height=size, width=size,
                                            num_frames=96)
    write_sample_file(root / "samples" / "sample_000000.h5", events, points, visible, height=size,
                      width=size, compression_level=5)
    (root / "splits").mkdir()
    (root / "splits" / "train.txt").write_text("0\n" * num_items)
    return len(events)


def _items_per_second(dataset: EventKubricDataset, workers: int, warmup: int, measured: int) -> float:
    loader = torch.utils.data.DataLoader(dataset, batch_size=1, num_workers=workers,
                                         worker_init_fn=_one_thread if workers else None)
    start = None
    for count, _batch in enumerate(loader, start=1):
        if count == warmup:
            start = time.perf_counter()
        if count == warmup + measured:
            break
    return measured / (time.perf_counter() - start)


def run_benchmark(quick: bool = False) -> dict[str, Any]:
    """Loader throughput figures as a JSON-able dict."""
    size, num_events = (128, 25_000) if quick else (512, 400_000)
    steps, bins, warmup, measured = 24, 10, 2, (4 if quick else 6)
    threads = torch.get_num_threads()
    _one_thread()
    try:
        with tempfile.TemporaryDirectory(prefix="ek-bench-loader-") as tmp:
            root = Path(tmp)
            total = _make_root(root, size, num_events, steps, warmup + measured + 2)
            dataset = EventKubricDataset(root, "train", num_steps=steps, num_events=num_events,
                                         num_bins=bins)
            one_core = _items_per_second(dataset, 0, warmup, measured)
            two_workers = _items_per_second(dataset, 2, warmup, measured)
            item = dataset[0]
    finally:
        torch.set_num_threads(threads)
    return {
        "height": size, "width": size, "num_steps": steps, "num_bins": bins, "num_events": num_events,
        "events_in_file": total, "events_used_per_item": int(item["num_events"].sum()),
        "item_megabytes": round(sum(v.numel() * v.element_size() for v in item.values()) / 1e6, 1),
        "items_per_s_1core": round(one_core, 3), "items_per_s_2workers": round(two_workers, 3),
        "target_items_per_s_per_core": TARGET_ITEMS_PER_S_PER_CORE,
        "meets_target_1core": bool(one_core >= TARGET_ITEMS_PER_S_PER_CORE),
        "cpu_count": os.cpu_count(), "load_average_1min": round(os.getloadavg()[0], 2), "quick": quick,
    }
