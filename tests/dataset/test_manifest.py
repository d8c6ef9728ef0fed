"""Splits: each sample's from (seed, index) alone, 80:15:5 in expectation, stable as the dataset grows."""

from __future__ import annotations

import json

from eventkubric.contract.layout import SPLITS
from eventkubric.dataset.manifest import split_of

FRACTIONS = (0.8, 0.15, 0.05)


def test_a_split_depends_on_seed_and_index_alone_and_follows_the_fractions():
    a = [split_of(i, 7, FRACTIONS) for i in range(20_000)]
    assert a == [split_of(i, 7, FRACTIONS) for i in range(20_000)]
    counts = [a.count(s) / len(a) for s in SPLITS]
    for share, expected in zip(counts, FRACTIONS):  # binomial: 4 standard deviations at most
        assert abs(share - expected) < 4 * (expected * (1 - expected) / len(a)) ** 0.5
    assert a != [split_of(i, 8, FRACTIONS) for i in range(20_000)]
    assert {split_of(i, 7, (1.0, 0.0, 0.0)) for i in range(200)} == {"train"}
    assert {split_of(i, 7, (0.0, 0.0, 1.0)) for i in range(200)} == {"test"}


def test_manifest_lists_every_sample_once(synthetic_dataset):
    manifest = json.loads((synthetic_dataset / "dataset.json").read_text())
    listed = [n for s in SPLITS for n in manifest["splits"][s]]
    assert sorted(listed) == [f"sample_{i:06d}.h5" for i in range(4)]
    assert manifest["counts"]["samples"] == 4 and manifest["status"] == "complete"
    for split in SPLITS:
        on_disk = (synthetic_dataset / "splits" / f"{split}.txt").read_text().split()
        assert on_disk == manifest["splits"][split]


def test_rewriting_the_manifest_keeps_each_sample_in_the_split_its_file_records(tmp_path, sample_writer):
    """A dataset made when splits came from a shuffle of N keeps them: the sample file is the record."""
    from eventkubric.config.settings import load_config
    from eventkubric.contract.layout import sample_path
    from eventkubric.dataset.manifest import write_manifest

    cfg = load_config("smoke")
    recorded = {i: next(s for s in SPLITS if s != split_of(i, 0, FRACTIONS)) for i in range(3)}
    for index, split in recorded.items():
        sample_writer(sample_path(tmp_path, index), index=index, split=split)
    manifest = write_manifest(tmp_path, cfg, 3)
    assert {i: s for s in SPLITS for i in range(3) if f"sample_{i:06d}.h5" in manifest["splits"][s]} == recorded
    assert write_manifest(tmp_path, cfg, 2)["num_samples"] == 3  # a smaller count never drops a sample
