"""An HDRI's compact sun found, taken out of the image and handed to a lamp with its light (issue 37).

The expected direction and solid angles are written here from the equirectangular layout (texel
(r, c) spans elevations asin-exact and azimuths pi (1 - 2 u)), not from the module's helpers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from eventkubric.render.hdri_sun import LUMINANCE, find_sun, without_sun

H, W = 64, 128


def sky(value: float = 0.5) -> np.ndarray:
    """A smooth sky: brighter towards the zenith, rows bottom-up, RGBA."""
    rows = (np.arange(H) + 0.5) / H
    texels = np.ones((H, W, 4), np.float32)
    texels[..., :3] = (value * (0.5 + rows))[:, None, None]
    return texels


def exact_solid_angle(row: int) -> float:
    """Solid angle of one texel of row `row`: (2 pi / W) (sin of its top elevation - sin of its bottom)."""
    top, bottom = math.pi * ((row + 1) / H - 0.5), math.pi * (row / H - 0.5)
    return 2 * math.pi / W * (math.sin(top) - math.sin(bottom))


def irradiance(texels: np.ndarray) -> float:
    """The image's luminance integrated over the sphere."""
    return float(sum((texels[r, :, :3] @ LUMINANCE).sum() * exact_solid_angle(r) for r in range(H)))


def with_sun(rows=(44, 45), cols=(20, 21), value=5000.0) -> np.ndarray:
    texels = sky()
    texels[rows[0]:rows[1] + 1, cols[0]:cols[1] + 1, :3] = value
    return texels


def test_a_compact_sun_is_found_at_its_direction_with_its_light():
    texels = with_sun()
    sun = find_sun(texels)
    assert sun is not None and sun.mask.sum() == 4
    elevation, azimuth = math.pi * (45 / H - 0.5), math.pi * (1 - 2 * 21 / W)  # the 2x2 block spans rows 44-46, columns 20-22
    expected = (math.cos(elevation) * math.cos(azimuth), math.cos(elevation) * math.sin(azimuth), math.sin(elevation))
    assert math.degrees(math.acos(min(1.0, float(np.dot(sun.direction, expected))))) < 0.5
    fill = float(np.median(texels[42:48, 18:24, 0][~sun.mask[42:48, 18:24]]))
    light = sum(2 * (5000.0 - fill) * exact_solid_angle(r) for r in (44, 45))
    assert sun.irradiance_rgb == pytest.approx((light,) * 3, rel=2e-3)
    assert math.pi * (sun.angle / 2) ** 2 == pytest.approx(sum(2 * exact_solid_angle(r) for r in (44, 45)), rel=0.01)


def test_the_world_without_its_sun_plus_the_lamp_holds_the_image_light():
    texels = with_sun()
    sun = find_sun(texels)
    rest = without_sun(texels, sun)
    assert rest[..., :3].max() < 1.0  # the sun's texels hold sky now
    lamp = float(np.dot(sun.irradiance_rgb, LUMINANCE))
    assert irradiance(rest) + lamp == pytest.approx(irradiance(texels), rel=2e-3)
    assert sun.share == pytest.approx(lamp / irradiance(texels), rel=2e-3)
    assert np.array_equal(rest[~sun.mask], texels[~sun.mask])


def test_a_sun_on_the_seam_is_one_sun():
    texels = sky()
    texels[40:42, [W - 1, 0], :3] = 5000.0  # the azimuth seam wraps
    sun = find_sun(texels)
    assert sun is not None and sun.mask.sum() == 4
    assert sun.direction[0] < -0.5 and abs(sun.direction[1]) < 0.05  # u = 0 and 1 look along -x


@pytest.mark.parametrize("case", ["no sun", "dim", "broad"])
def test_no_lamp_where_the_brightest_spot_is_no_compact_sun(case):
    texels = sky()
    if case == "dim":  # compact but a small share of the light
        texels[44, 20, :3] = 20.0
    if case == "broad":  # bright, but a quarter of the upper sky: the importance map samples it well
        texels[40:60, 0:32, :3] = 50.0
    assert find_sun(texels) is None
