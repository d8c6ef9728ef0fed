"""Per-(dataset seed, sample index, stage) random generators, so stages never share or leak randomness."""

import zlib

import numpy as np


def stage_rng(seed: int, index: int, stage: str) -> np.random.Generator:
    """Generator for one stage of one sample; seed 0 is an ordinary seed (unlike Kubric's `--seed 0`)."""
    if seed < 0 or index < 0:
        raise ValueError("seed and index must be non-negative")
    stage_key = zlib.crc32(stage.encode("utf-8"))
    return np.random.default_rng(np.random.SeedSequence([seed, index, stage_key]))
