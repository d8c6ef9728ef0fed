"""The tracker benchmark measures the tiny model end to end (one timed step of each kind)."""

import pytest
import torch

from eventkubric.bench.tracker import measure


def test_tiny_benchmark_reports_positive_rates():
    result = measure("tiny", 1, torch.device("cpu"))
    assert result["parameters"] == 75291 and result["resolution"] == 64
    assert result["train_steps_per_s"] > 0 and result["inference_frames_per_s"] > 0
    assert abs(result["train_steps_per_s"] * result["train_seconds_per_step"] - 1) < 1e-9
    assert result["inference_frames_per_s"] * result["inference_seconds_per_item"] == \
        pytest.approx(result["steps_per_item"])


def test_the_published_etap_variant_is_measured_when_asked():
    """The bench must time the model it names: the etap variant has its own (fixed-width) network."""
    own, published = (measure("micro", 1, torch.device("cpu"), variant=v) for v in ("etap_style", "etap"))
    assert (own["variant"], published["variant"]) == ("etap_style", "etap")
    assert published["parameters"] != own["parameters"] and published["train_steps_per_s"] > 0
