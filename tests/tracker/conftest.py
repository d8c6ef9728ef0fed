"""Tiny tracker configs and synthetic items shared by the tracker tests."""

import pytest
import torch

from eventkubric.tracker.config import load_tracker_config


@pytest.fixture(autouse=True)
def _one_thread():
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


@pytest.fixture
def tiny_config():
    return load_tracker_config("train_tiny")

