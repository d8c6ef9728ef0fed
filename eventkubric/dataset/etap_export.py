"""Export a dataset in the sample layout the public ETAP code (tub-rip/ETAP) reads.

OUT/<split>/sample_XXXXXX/ holds `annotations.npy` (a pickled dict: `target_points` float32 [P,T,2] in
raster coordinates, pixel centres at +0.5, and `occluded` bool [P,T]), `data.hdf5` (`rgba` uint8 [T,H,W,4]
stored as BGRA with opaque alpha, since ETAP flips the channel axis and blends with alpha; plus the kept
annotations), `events/NNNNN.npz` (x, y, t in int64 ns, p in +-1) and `metadata.json`.

ETAP places frame k at k*2.0/95 s whatever the frame rate; by default event times are scaled so that our
frame k (k/fps s) lands there too, and the scale is recorded in metadata.json.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import h5py
import numpy as np

from eventkubric.atomic import partial_path, remove_stale_partials
from eventkubric.contract.codecs import read_frames
from eventkubric.contract.etap_time import ETAP_DURATION_S, ETAP_FRAMES, RASTER_OFFSET, exported_event_ns, time_scale
from eventkubric.contract.event_window import EventWindow
from eventkubric.contract.layout import SPLITS, read_split
from eventkubric.contract.sample_file import open_sample
from eventkubric.contract.schema import (ATTR, BACKWARD_FLOW, DEPTH, EVENT_FIELDS, EVENT_T, FIELDS, FORWARD_FLOW,
                                         FRAMES, NORMALS, OBJECT_COORDINATES, RGB, SEGMENTATION, TRACK_POINTS,
                                         TRACK_VISIBLE)
from eventkubric.dataset.pack import write_json_atomic
from eventkubric.errors import DatasetError

ETAP_MIN_TRACKS = 500  # its evaluation config's traj_per_sample; samples with P <= this are skipped
ANNOTATION_NAMES = {DEPTH.name: "depth", SEGMENTATION.name: "segmentation", NORMALS.name: "normal",
                    OBJECT_COORDINATES.name: "object_coordinates", FORWARD_FLOW.name: "forward_flow",
                    BACKWARD_FLOW.name: "backward_flow"}  # ours -> ETAP's names


def write_annotations(h5: h5py.File, folder: Path) -> int:
    points = h5[TRACK_POINTS.key][:].astype(np.float32) + np.float32(RASTER_OFFSET)
    occluded = ~h5[TRACK_VISIBLE.key][:].astype(bool)
    np.save(folder / "annotations.npy", {"target_points": points, "occluded": occluded}, allow_pickle=True)
    return len(points)


def write_frames(h5: h5py.File, folder: Path) -> None:
    frames = h5[FRAMES]
    count, height, width, _ = frames[RGB.name].shape
    with h5py.File(folder / "data.hdf5", "w") as out:
        rgba = out.create_dataset("rgba", shape=(count, height, width, 4), dtype=np.uint8,
                                  chunks=(1, height, width, 4))
        for k in range(count):
            rgb = read_frames(frames[RGB.name], k)
            rgba[k] = np.concatenate([rgb[..., ::-1], np.full((height, width, 1), 255, np.uint8)], axis=-1)
        out.create_dataset("subsample_indices", data=np.arange(count, dtype=np.int64))
        for ours, theirs in ANNOTATION_NAMES.items():
            if ours in frames:
                data = frames[ours]
                shape = data.shape if data.ndim == 4 else (*data.shape, 1)
                target = out.create_dataset(theirs, shape=shape, dtype=FIELDS[data.name.lstrip("/")].dtype,
                                            chunks=(1, *shape[1:]))
                for k in range(count):
                    target[k] = read_frames(data, k).reshape(shape[1:])


def write_events(h5: h5py.File, folder: Path, scale: float, per_file: int) -> int:
    (folder / "events").mkdir()
    window = EventWindow(h5)
    count = len(window)
    for number, start in enumerate(range(0, max(count, 1), per_file)):
        events = window.read(start, min(count, start + per_file))
        columns = {f.name: events[f.name] for f in EVENT_FIELDS}  # x, y, t, p: the npz order
        columns[EVENT_T.name] = exported_event_ns(columns[EVENT_T.name], scale)
        np.savez(folder / "events" / f"{number:05d}.npz", **columns)
    return count


def export_sample(source: Path, folder: Path, map_time: bool, per_file: int) -> dict:
    """Write one sample folder (into a temporary name, renamed when complete)."""
    tmp = partial_path(folder)
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    with open_sample(source) as h5:
        fps = float(h5.attrs[ATTR.fps])
        scale = time_scale(fps, map_time)
        tracks = write_annotations(h5, tmp)
        write_frames(h5, tmp)
        events = write_events(h5, tmp, scale, per_file)
        metadata = {
            "source": str(source), "index": int(h5.attrs[ATTR.index]), "seed": int(h5.attrs[ATTR.seed]),
            "split": str(h5.attrs[ATTR.split]), "width": int(h5.attrs[ATTR.width]),
            "height": int(h5.attrs[ATTR.height]), "num_frames": int(h5.attrs[ATTR.num_frames]), "fps": fps,
            "num_events": events, "num_tracks": tracks,
            "contrast_threshold_pos": float(h5.attrs[ATTR.contrast_threshold_pos]),
            "contrast_threshold_neg": float(h5.attrs[ATTR.contrast_threshold_neg]),
            "raster_offset_px": RASTER_OFFSET,
            "time_base": {"mapped_to_etap": map_time, "scale": scale,
                          "frame_time_s": f"k*{ETAP_DURATION_S}/{ETAP_FRAMES - 1}" if map_time else f"k/{fps}",
                          "event_t_unit": "ns"},
            "etap_usable": tracks > ETAP_MIN_TRACKS and int(h5.attrs[ATTR.num_frames]) == ETAP_FRAMES,
        }
    write_json_atomic(tmp / "metadata.json", metadata)
    shutil.rmtree(folder, ignore_errors=True)
    tmp.rename(folder)
    return metadata


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dataset", help="dataset folder made by eventkubric-gen")
    parser.add_argument("out", help="output folder (OUT/<split>/sample_XXXXXX/)")
    parser.add_argument("--splits", nargs="+", choices=SPLITS, default=list(SPLITS))
    parser.add_argument("--no-time-mapping", dest="map_time", action="store_false",
                        help="keep event times at k/fps instead of mapping frame k to k*2.0/95 s")
    parser.add_argument("--events-per-file", type=int, default=1_000_000)


def run(args: argparse.Namespace) -> int:
    root, out = Path(args.dataset), Path(args.out)
    if args.events_per_file <= 0:
        raise DatasetError(f"--events-per-file must be >= 1, got {args.events_per_file}")
    lists = {split: read_split(root, split) for split in args.splits}
    unusable = 0
    remove_stale_partials(out)
    for split, entries in lists.items():
        remove_stale_partials(out / split)
        for _, path in entries:
            meta = export_sample(path, out / split / path.stem, args.map_time, args.events_per_file)
            unusable += not meta["etap_usable"]
    total = sum(len(v) for v in lists.values())
    print(f"exported {total} samples to {out} ({', '.join(f'{s}: {len(v)}' for s, v in lists.items())})")
    if unusable:
        print(f"note: {unusable} samples have <= {ETAP_MIN_TRACKS} tracks or not {ETAP_FRAMES} frames; "
              "ETAP's loader skips or cannot index them")
    write_json_atomic(out / "export.json", {"source": str(root), "map_time": args.map_time,
                                            "counts": {s: len(v) for s, v in lists.items()}})
    return 0
