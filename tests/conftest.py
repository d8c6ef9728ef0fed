"""Shared fixtures (the smoke configuration every stage test starts from) and the suite's file order."""

import os

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "2")

# The files that take minutes, slowest first (seconds each in `make test` on 2 busy cores, 2026-12-25).
# They run first: `make test` hands whole files to two xdist workers in collection order
# (--no-loadscope-reorder), so one worker no longer runs the slowest alone at the end (1,009 s before).
SLOW_FIRST = ("tests/tracker/test_learns_to_track.py",  # 297
              "tests/tracker/test_learning_bench.py",  # 207
              "tests/generate/test_gen_end_to_end.py",  # 154
              "tests/tracker/test_etap_training.py",  # 149
              "tests/tracker/test_padded_tracks.py",  # 71
              "tests/upsample/test_fidelity.py",  # 70
              "tests/generate/test_crash_isolation.py")  # 62


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    rank = {path: place for place, path in enumerate(SLOW_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::")[0], len(SLOW_FIRST)))  # stable: the rest as found


@pytest.fixture
def smoke_config():
    from eventkubric.config.settings import load_config

    return load_config("smoke")
