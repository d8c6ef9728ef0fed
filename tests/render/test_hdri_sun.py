"""An HDRI's compact suns found, taken out of the image and handed to lamps with their light (issue 37).

The expected direction and solid angles are written here from the equirectangular layout (texel
(r, c) spans elevations asin-exact and azimuths pi (1 - 2 u)), not from the module's helpers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from eventkubric.render.hdri_sun import LUMINANCE, find_suns, without_suns

H, W = 128, 256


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


def with_sun(rows=(100, 101), cols=(40, 41), value=5000.0, texels=None) -> np.ndarray:
    texels = sky() if texels is None else texels
    texels[rows[0]:rows[1] + 1, cols[0]:cols[1] + 1, :3] = value
    return texels


def test_a_compact_sun_is_found_at_its_direction_with_its_light():
    texels = with_sun()
    (sun,) = find_suns(texels)
    assert sun.mask.sum() == 4
    # texel rows 100-101 span elevations pi (100/H - 0.5) .. pi (102/H - 0.5); columns 40-41 likewise
    elevation, azimuth = math.pi * (101 / H - 0.5), math.pi * (1 - 2 * 41 / W)
    expected = (math.cos(elevation) * math.cos(azimuth), math.cos(elevation) * math.sin(azimuth), math.sin(elevation))
    assert math.degrees(math.acos(min(1.0, float(np.dot(sun.direction, expected))))) < 0.5
    fill = float(np.median(texels[98:104, 38:44, 0][~sun.mask[98:104, 38:44]]))
    light = sum(2 * (5000.0 - fill) * exact_solid_angle(r) for r in (100, 101))
    assert sun.irradiance_rgb == pytest.approx((light,) * 3, rel=2e-3)
    assert math.pi * (sun.angle / 2) ** 2 == pytest.approx(sum(2 * exact_solid_angle(r) for r in (100, 101)), rel=0.01)


def test_the_world_without_its_suns_plus_the_lamps_holds_the_image_light():
    texels = with_sun(texels=with_sun(rows=(80, 80), cols=(200, 201), value=3000.0))
    suns = find_suns(texels)
    assert [int(s.mask.sum()) for s in suns] == [4, 2]  # brightest first, each its own lamp
    rest = without_suns(texels, suns)
    assert rest[..., :3].max() < 1.0  # the suns' texels hold sky now
    lamps = sum(float(np.dot(s.irradiance_rgb, LUMINANCE)) for s in suns)
    assert irradiance(rest) + lamps == pytest.approx(irradiance(texels), rel=2e-3)
    assert sum(s.share for s in suns) == pytest.approx(lamps / irradiance(texels), rel=2e-3)
    outside = ~(suns[0].mask | suns[1].mask)
    assert np.array_equal(rest[outside], texels[outside])


def test_a_sun_on_the_seam_is_one_sun():
    texels = sky()
    texels[90:92, [W - 1, 0], :3] = 5000.0  # the azimuth seam wraps
    (sun,) = find_suns(texels)
    assert sun.mask.sum() == 4
    assert sun.direction[0] < -0.5 and abs(sun.direction[1]) < 0.05  # u = 0 and 1 look along -x


@pytest.mark.parametrize("case", ["no sun", "dim", "broad"])
def test_no_lamp_where_the_bright_spots_are_no_compact_suns(case):
    texels = sky()
    if case == "dim":  # compact but a small share of the light
        texels[100, 40, :3] = 20.0
    if case == "broad":  # bright, but a large patch of the upper sky: the importance map samples it well
        texels[90:110, 0:32, :3] = 50.0
    assert find_suns(texels) == []
