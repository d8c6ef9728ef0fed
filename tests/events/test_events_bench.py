"""The benchmark's numpy baseline must compute the same events as the simulator, or its ratio is void."""

import numpy as np
import pytest

from eventkubric.events import simulate_events
from eventkubric.events.bench import moving_texture, numpy_esim, run_benchmark


def test_numpy_baseline_matches_the_simulator():
    frames, times = moving_texture(6, size=40)
    expected = simulate_events(frames, times, 0.25, 0.25)
    assert len(expected) > 200
    assert np.array_equal(numpy_esim(frames, times, 0.25, 0.25), expected)


@pytest.mark.slow
def test_quick_benchmark_reports_matching_figures():
    result = run_benchmark(quick=True)
    assert result["identical_to_numpy_loop"] and result["events"] > 0
    assert result["width"] == result["height"] == 512
