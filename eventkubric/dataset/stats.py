"""Dataset statistics: events per sample, event rate over time, track visibility, objects per scene.

Printed as a summary and saved as PNG plots (matplotlib, no display needed), with a contact sheet of
the first samples (`eventkubric.dataset.contact_sheet`).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eventkubric.contract.event_window import EventWindow
from eventkubric.contract.layout import list_samples
from eventkubric.contract.sample_file import open_sample
from eventkubric.contract.schema import EVENT_NOISE, MS_TO_IDX, OBJECT_IS_DYNAMIC, TRACK_VISIBLE
from eventkubric.dataset.contact_sheet import write_contact_sheet
from eventkubric.errors import DatasetError


@dataclass
class SampleStats:
    name: str
    events: int
    rate_per_ms: np.ndarray  # events in each millisecond
    visibility: float  # fraction of (track, frame) pairs visible
    objects: int
    dynamic: int
    noise: int | None = None  # events flagged as noise (events/noise); None where the file does not say


def sample_stats(path: Path) -> SampleStats:
    with open_sample(path) as h5:
        ms_to_idx = h5[MS_TO_IDX.key][:].astype(np.int64)
        count = len(EventWindow(h5))
        rate = np.diff(np.append(ms_to_idx, count))
        visible = h5[TRACK_VISIBLE.key][:] if TRACK_VISIBLE.key in h5 else np.zeros(0, bool)  # none: recordings
        dynamic = h5[OBJECT_IS_DYNAMIC.key][:] if OBJECT_IS_DYNAMIC.key in h5 else np.zeros(0, bool)
        noise = int(np.count_nonzero(h5[EVENT_NOISE.key][:])) if EVENT_NOISE.key in h5 else None
        return SampleStats(path.stem, count, rate, float(visible.mean()) if visible.size else 0.0,
                           len(dynamic), int(dynamic.sum()), noise)


def summary(stats: list[SampleStats]) -> str:
    def row(label: str, values: np.ndarray, fmt: str) -> str:
        return (f"{label:<28} mean {values.mean():{fmt}}  min {values.min():{fmt}}  "
                f"max {values.max():{fmt}}")

    events = np.array([s.events for s in stats], dtype=float)
    peak = np.array([s.rate_per_ms.max(initial=0) * 1000 for s in stats], dtype=float)
    flagged = [s for s in stats if s.noise is not None]
    noise_rows = [
        f"noise flagged in {len(flagged)} of {len(stats)} samples (shot noise, hot pixels):",
        row("  signal events per sample", np.array([s.events - s.noise for s in flagged], dtype=float), ".0f"),
        row("  noise events per sample", np.array([s.noise for s in flagged], dtype=float), ".0f"),
    ] if flagged else []
    return "\n".join([
        f"samples: {len(stats)}",
        row("events per sample", events, ".0f"),
        *noise_rows,
        row("peak event rate (ev/s)", peak, ".3g"),
        row("track visibility ratio", np.array([s.visibility for s in stats]), ".3f"),
        row("objects per scene", np.array([s.objects for s in stats], dtype=float), ".1f"),
        row("dynamic objects per scene", np.array([s.dynamic for s in stats], dtype=float), ".1f"),
    ])


def plot(stats: list[SampleStats], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    written = []
    figures = {
        "events_per_sample.png": ("events per sample", "samples",
                                  lambda ax: ax.hist([s.events for s in stats], bins=20)),
        "visibility_ratio.png": ("visible fraction of track points", "samples",
                                 lambda ax: ax.hist([s.visibility for s in stats], bins=20, range=(0, 1))),
        "object_counts.png": ("objects per scene (static + dynamic)", "samples",
                              lambda ax: ax.hist([s.objects for s in stats],
                                                 bins=np.arange(max(s.objects for s in stats) + 2) - 0.5)),
    }
    for name, (xlabel, ylabel, draw) in figures.items():
        fig, ax = plt.subplots(figsize=(5, 3.5))
        draw(ax)
        ax.set_xlabel(xlabel), ax.set_ylabel(ylabel)
        fig.tight_layout(), fig.savefig(out / name, dpi=100), plt.close(fig)
        written.append(out / name)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    longest = max(len(s.rate_per_ms) for s in stats)
    rates = np.full((len(stats), longest), np.nan)
    for i, s in enumerate(stats):
        rates[i, :len(s.rate_per_ms)] = s.rate_per_ms * 1000
        ax.plot(rates[i], color="0.7", lw=0.5)
    ax.plot(np.nanmean(rates, axis=0), color="C0", lw=1.5, label="mean")
    ax.set_xlabel("time (ms)"), ax.set_ylabel("event rate (events/s)"), ax.legend()
    fig.tight_layout(), fig.savefig(out / "event_rate.png", dpi=100), plt.close(fig)
    written.append(out / "event_rate.png")
    return written


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dataset", help="dataset folder made by eventkubric-gen")
    parser.add_argument("--out", default=None, help="folder for the PNG plots (default DATASET/stats)")
    parser.add_argument("--sheet-samples", type=int, default=8,
                        help="samples on the contact sheet (contact_sheet.png; 0: none)")


def run(args: argparse.Namespace) -> int:
    root = Path(args.dataset)
    paths = list(list_samples(root).values())
    if not paths:
        raise DatasetError(f"no sample files under '{root}/samples'; generate some with eventkubric-gen")
    if args.sheet_samples < 0:
        raise DatasetError("--sheet-samples must be >= 0")
    stats = [sample_stats(p) for p in paths]
    print(summary(stats))
    out = Path(args.out) if args.out else root / "stats"
    for path in plot(stats, out):
        print(f"wrote {path}")
    if args.sheet_samples:
        height, width = write_contact_sheet(paths[:args.sheet_samples], out / "contact_sheet.png")
        print(f"wrote {out / 'contact_sheet.png'} ({min(len(paths), args.sheet_samples)} samples, {width}x{height})")
    return 0
