"""Shared fixtures for the upsample tests: the installed network and a band-limited test texture."""

import numpy as np
import pytest
import torch

from eventkubric.upsample.synthetic import SinusoidTexture


@pytest.fixture(scope="session")
def rife_net():
    """The real RIFE HDv3 network with the installed weights (`make install`), on the CPU."""
    from eventkubric.upsample.rife import RIFE

    torch.set_num_threads(2)
    return RIFE.from_checkpoint(device="cpu")


@pytest.fixture(scope="session")
def texture():
    """A function (x, y) -> [.., 3] texture in about [0.1, 0.9], exact at sub-pixel positions."""
    tex = SinusoidTexture(np.random.default_rng(7))

    def sample(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.clip(0.5 + 0.5 * tex(x, y), 0.0, 1.0).astype(np.float32)

    return sample
