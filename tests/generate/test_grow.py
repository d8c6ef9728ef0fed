"""A dataset grows: more samples in an existing folder makes only the new ones, and no existing sample's
bytes or split change. Asking for fewer is refused (tests/generate/test_gen_inputs.py)."""

from __future__ import annotations

import json

from eventkubric.cli import main
from eventkubric.config.settings import load_config
from eventkubric.contract.layout import SPLITS
from eventkubric.dataset.manifest import split_of


def _files(root):
    return {p.name: (p.stat().st_ino, p.read_bytes()) for p in sorted((root / "samples").glob("*.h5"))}


def _listed(root):
    return {name: split for split in SPLITS for name in (root / "splits" / f"{split}.txt").read_text().split()}


def test_more_samples_make_only_the_new_ones_and_move_no_split(gen, tmp_path):
    out = tmp_path / "grows"
    gen.run(out, 3, *gen.fast)
    before, listed = _files(out), _listed(out)
    result = gen.run(out, 5, *gen.fast)
    assert "2 made, 3 already there" in result.stdout
    after = _files(out)
    assert {name: after[name] for name in before} == before  # the same files, untouched
    grown = _listed(out)
    assert {name: grown[name] for name in listed} == listed and len(grown) == 5
    fractions = load_config("smoke").dataset.split_fractions
    assert all(grown[f"sample_{i:06d}.h5"] == split_of(i, 0, fractions) for i in range(5))
    manifest = json.loads((out / "dataset.json").read_text())
    assert manifest["num_samples"] == 5 and manifest["status"] == "complete"
    assert not list(out.rglob("*.tmp*")) and not list(out.rglob(".*"))  # every rewrite was a rename
    assert main(["validate", str(out)]) == 0
