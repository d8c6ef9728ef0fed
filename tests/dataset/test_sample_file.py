"""Packing (dropping unkept annotations by copying) and atomic publishing."""

from __future__ import annotations

import json
import os

import h5py
import numpy as np

from eventkubric.atomic import partial_path
from eventkubric.contract.codecs import read_frames
from eventkubric.contract.event_window import read_events
from eventkubric.contract.layout import list_samples, sample_index, sample_path
from eventkubric.dataset.checks import check_sample
from eventkubric.dataset.pack import pack, publish


def test_pack_drops_unkept_annotations_and_copies_the_rest_exactly(synthetic_sample, tmp_path):
    target = tmp_path / "packed.h5"
    with h5py.File(synthetic_sample, "r") as work:
        cfg = json.loads(work.attrs["config"])
        cfg["output"]["annotations"] = ["depth", "segmentation"]
        drop = [f"frames/{n}" for n in ("radiance", "normals", "object_coordinates", "forward_flow",
                                        "backward_flow")]
        pack(work, target, drop, {"config": json.dumps(cfg), "split": "val"})
        with h5py.File(target, "r") as out:
            assert sorted(out["frames"]) == ["depth", "rgb", "segmentation", "timestamps"]
            for key in ("tracks/points", "objects/asset_id"):  # copied as they are
                np.testing.assert_array_equal(out[key][:], work[key][:])
                assert out[key].compression_opts == work[key].compression_opts
            np.testing.assert_array_equal(read_frames(out["frames/rgb"]), work["frames/rgb"][:])  # lossless
            np.testing.assert_array_equal(read_events(out), read_events(work))  # re-encoded, lossless
            np.testing.assert_allclose(read_frames(out["frames/depth"]), work["frames/depth"][:], rtol=2 ** -11)
            assert out.attrs["split"] == "val" and out.attrs["fps"] == work.attrs["fps"]
            sizes = json.loads(out.attrs["stored_bytes"])
            assert set(sizes) == {"events", "frames", "tracks", "camera", "objects"}
            assert 0 < sizes["frames"] < target.stat().st_size
    assert target.stat().st_size < synthetic_sample.stat().st_size
    assert check_sample(target).ok


def test_publish_is_a_rename_into_samples(synthetic_sample, tmp_path):
    root = tmp_path / "ds"
    (root / "samples").mkdir(parents=True)
    inode = os.stat(synthetic_sample).st_ino
    final = publish(synthetic_sample, root, 12)
    assert final == sample_path(root, 12) and os.stat(final).st_ino == inode
    assert not synthetic_sample.exists()
    partial_path(sample_path(root, 13)).write_text("partial")
    assert list(list_samples(root)) == [12] and sample_index("sample_000012.h5") == 12

