"""The tracker benchmark measures the tiny model end to end (one timed step of each kind)."""

import pytest
import torch

from eventkubric.tracker.bench import measure


def test_tiny_benchmark_reports_positive_rates():
    result = measure("tiny", 1, torch.device("cpu"))
    assert result["parameters"] == 84007 and result["resolution"] == 64
    assert result["train_steps_per_s"] > 0 and result["inference_frames_per_s"] > 0
    assert abs(result["train_steps_per_s"] * result["train_seconds_per_step"] - 1) < 1e-9
    assert result["inference_frames_per_s"] * result["inference_seconds_per_item"] == \
        pytest.approx(result["steps_per_item"])
