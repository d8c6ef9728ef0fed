"""Temporary files of killed writers are found and removed by their one naming pattern; a live writer's
(this process, or another host sharing the folder) and foreign hidden files are left alone."""

from __future__ import annotations

from eventkubric.atomic import atomic_path, partial_path, remove_stale_partials
from tests.killed_writer import killed_write


def test_leftovers_of_killed_writers_are_removed_and_nothing_else(tmp_path):
    dead_file = killed_write(tmp_path / "dataset.json")
    dead_folder = killed_write(tmp_path / "sample_000001", kind="folder")
    live = partial_path(tmp_path / "train.txt")  # this process is writing it
    live.write_text("in progress")
    elsewhere = tmp_path / ".dataset.json.otherhost-1.partial"  # another host's writer: not ours to judge
    foreign = tmp_path / ".keep.tmp"
    for path in (elsewhere, foreign):
        path.write_text("x")
    assert sorted(remove_stale_partials(tmp_path)) == sorted([dead_file, dead_folder])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([live.name, elsewhere.name, foreign.name])


def test_atomic_write_leaves_only_the_target(tmp_path):
    with atomic_path(tmp_path / "a" / "x.txt") as tmp:
        assert tmp == partial_path(tmp_path / "a" / "x.txt")
        tmp.write_text("done")
    assert [p.name for p in (tmp_path / "a").iterdir()] == ["x.txt"]
