"""The floor of a paper scene is as bright as in a converged render of it (issue 37).

Seed 4's floor once came out 13 % darker than a 256-sample render: the HDRI's world importance map was
coarser than the image, so the sun was found by rare, very bright samples, which adaptive sampling
stopped early on and the denoiser flattened. Frame 0 of that scene at 64² against a 256-sample render of
it (adaptive sampling off, lit by the HDRI's own texels); the same check on the coarse map with the old
adaptive sampling (the biased setting) must fail. The preset lights the scene with the HDRI's sun as a
lamp, which must light it as the texels it replaces do.
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from eventkubric.bench.image_bias import floor_brightness_ratio, floor_mask, luminance
from eventkubric.config.settings import load_config
from eventkubric.contract.schema import DEPTH, NORMALS, RADIANCE, SEGMENTATION
from eventkubric.generate.chain import SampleKey, run_chain, scene_to_render
from eventkubric.render import blender_scene

KEY = SampleKey(4, 0)
# `bench render`'s scene: seed 4 drawn for a 2-frame clip is lit by city.exr, whose sun is a few texels
SIZE = ("render.width=64", "render.height=64", "render.num_frames=2")
PURE = ("render.samples=256", "render.adaptive_threshold=0", "render.adaptive_min_samples=0",
        "render.hdri_sun_lamp=false")  # converged on the HDRI's own texels, whatever the preset's shortcuts
# measured: the preset (32 samples, the sun as a lamp) 1.001, 32 samples lit by the sun's texels 0.997,
# the coarse map with the old adaptive sampling 0.776; at 64² (16x fewer pixels than the bench's 256²)
# the denoiser alone moves the floor ~1 %
TOLERANCE = 0.02


def floor_of(tmp_path, name, overrides=(), size=SIZE):
    """Frame 0's radiance and floor mask, rendered with the preset at 64² (or `size`) plus `overrides`."""
    cfg = load_config("eventkubric", overrides=[*size, *overrides])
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
    radiance, mask = floor_of(tmp_path, "coarse", ("render.adaptive_threshold=0.1", "render.adaptive_min_samples=16",
                                                   "render.hdri_sun_lamp=false"))
    assert floor_brightness_ratio(radiance, reference[0], mask) < 1.0 - 2 * TOLERANCE


def test_the_sun_lamp_lights_the_scene_as_the_hdri_texels_it_replaces(tmp_path):
    """city.exr's sun as a lamp (render/hdri_sun.py) against the same scene lit by the sun's texels, both
    undenoised at 512 samples: the same floor brightness and the same shadows. Measured at 48²: floor
    0.9985, mean pixel difference 3.7 % of the mean (noise); the lamp mirrored to the wrong side of the
    sky gave 0.871 and 11.9 %."""
    size, pure = ("render.width=48", "render.height=48", "render.num_frames=2"), ("render.samples=512", "render.denoise=false")
    texels, mask = floor_of(tmp_path, "texels", (*pure, "render.hdri_sun_lamp=false"), size)
    lamp, _ = floor_of(tmp_path, "lamp", (*pure, "render.hdri_sun_lamp=true"), size)
    assert mask.mean() > 0.1
    assert abs(floor_brightness_ratio(lamp, texels, mask) - 1.0) < 0.015
    difference = np.abs(luminance(lamp) - luminance(texels)).mean() / luminance(texels).mean()
    assert difference < 0.06
