"""The floor of a paper scene is as bright as in a converged render of it (issue 37).

Seed 4's floor once came out 13 % darker than a 256-sample render: the HDRI's world importance map was
coarser than the image, so the sun was found by rare, very bright samples, which adaptive sampling
stopped early on and the denoiser flattened. Frame 0 of that scene at 64² against a 256-sample render of
it (adaptive sampling off); the same check on the coarse map with the old adaptive sampling (the biased
setting) must fail.
"""

from __future__ import annotations

import h5py
import pytest

from eventkubric.bench.image_bias import floor_brightness_ratio, floor_mask
from eventkubric.config.settings import load_config
from eventkubric.contract.schema import DEPTH, NORMALS, RADIANCE, SEGMENTATION
from eventkubric.generate.chain import SampleKey, run_chain, scene_to_render
from eventkubric.render import blender_scene

KEY = SampleKey(4, 0)
# `bench render`'s scene: seed 4 drawn for a 2-frame clip is lit by city.exr, whose sun is a few texels
SIZE = ("render.width=64", "render.height=64", "render.num_frames=2")
PURE = ("render.samples=256", "render.adaptive_threshold=0", "render.adaptive_min_samples=0")
# measured: the preset 0.988, the coarse map with the old adaptive sampling 0.776; at 64² (16x fewer pixels
# than the bench's 256², where the preset is within 0.35 %) the denoiser alone moves the floor ~1 %
TOLERANCE = 0.02


def floor_of(tmp_path, name, overrides=()):
    """Frame 0's radiance and floor mask, rendered with the preset at 64² plus `overrides`."""
    cfg = load_config("eventkubric", overrides=[*SIZE, *overrides])
    with h5py.File(tmp_path / f"{name}.h5", "w") as h5:
        frames = run_chain(scene_to_render(h5), KEY, cfg, KEY)
        return frames[RADIANCE.name][0], floor_mask(*(frames[f.name][0] for f in (SEGMENTATION, NORMALS, DEPTH)))


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    return floor_of(tmp_path_factory.mktemp("pure"), "pure", PURE)


def test_the_preset_renders_the_floor_as_bright_as_a_pure_256_sample_render(tmp_path, reference):
    radiance, mask = floor_of(tmp_path, "preset")
    assert mask.mean() > 0.1  # the floor is a large flat area of this view
    assert abs(floor_brightness_ratio(radiance, reference[0], mask) - 1.0) < TOLERANCE


def test_a_world_map_coarser_than_the_hdri_darkens_the_floor(tmp_path, reference, monkeypatch):
    monkeypatch.setattr(blender_scene, "hdri_map_resolution", lambda image: blender_scene.WORLD_MAP_RESOLUTION)
    radiance, mask = floor_of(tmp_path, "coarse", ("render.adaptive_threshold=0.1", "render.adaptive_min_samples=16"))
    assert floor_brightness_ratio(radiance, reference[0], mask) < 1.0 - 2 * TOLERANCE
