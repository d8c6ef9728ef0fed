"""A dataset made before a config key existed resumes: the key's default reproduces what came before it.
A stored value that differs from the run's still refuses (exit 2 through the CLI)."""

from __future__ import annotations

import json

import pytest

from eventkubric.config.settings import load_config
from eventkubric.contract.layout import MANIFEST
from eventkubric.dataset.manifest import identity
from eventkubric.errors import DatasetError
from eventkubric.generate.command import check_existing


def _dataset_made_without(root, cfg, section: str, key: str) -> None:
    stored = {**identity(cfg), "num_samples": 2}
    del stored["config"][section][key]
    root.mkdir()
    (root / MANIFEST).write_text(json.dumps(stored))


def test_a_key_added_since_takes_its_default(tmp_path):
    cfg = load_config("smoke")
    _dataset_made_without(tmp_path / "old", cfg, "upsample", "rife_blend")
    check_existing(tmp_path / "old", cfg, 2, overwrite=False)  # no error: the same dataset


def test_a_key_added_since_set_to_another_value_refuses(tmp_path):
    cfg = load_config("smoke", overrides=["upsample.rife_blend=time"])
    _dataset_made_without(tmp_path / "old", cfg, "upsample", "rife_blend")
    with pytest.raises(DatasetError, match='upsample.rife_blend "visibility" -> "time"'):
        check_existing(tmp_path / "old", cfg, 2, overwrite=False)
