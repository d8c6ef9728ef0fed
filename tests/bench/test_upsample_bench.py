"""`bench upsample`'s lanes figure: one interval at a time against one per core, on a real render."""

import os

from eventkubric.bench.upsample import lanes_speedup
from eventkubric.config.settings import load_config


def test_lanes_are_timed_side_by_side_on_the_paper_interpolator_and_give_the_same_stream(tmp_path):
    result = lanes_speedup(load_config("smoke"), tmp_path, size=48, repeats=1)
    assert result["lanes"] == len(os.sched_getaffinity(0)) and result["interpolator"] == "exact"
    assert result["bit_identical"] is True
    assert result["one_lane_s"] > 0 and result["all_lanes_s"] > 0
    assert result["speedup"] > 0
