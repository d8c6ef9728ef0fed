"""The physics keys this stage added are validated like every other key."""

import pytest

from eventkubric.config import load_config
from eventkubric.errors import ConfigError


def test_settle_max_frames_below_settle_frames_is_rejected():
    with pytest.raises(ConfigError, match="physics.settle_max_frames"):
        load_config("smoke", overrides=["physics.settle_frames=50", "physics.settle_max_frames=10"])


def test_negative_rest_speed_is_rejected():
    with pytest.raises(ConfigError, match="physics.rest_speed"):
        load_config("smoke", overrides=["physics.rest_speed=-1"])
