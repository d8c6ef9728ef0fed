"""An HDRI's suns as lamps: the few texels that hold a large share of its light, taken out of the world.

`city.exr` puts 22 % of its light in 6 of its 524,288 texels. Cycles finds them through the world's
importance map, but at tens of samples per pixel most floor pixels still miss them or catch them only
through rare paths, so the typical render is darker than its expectation and the denoiser flattens what
is left (docs/render.md, "The floor's brightness bias"). A sun lamp of the same direction, size and
irradiance is sampled directly by every shading point, so its light has no heavy tail. The texels it
replaces are filled with their surroundings, so the world plus the lamps carry the image's light. Some
HDRIs hold several such spots (interior.exr two, night.exr its street lamps): each gets a lamp.

Pure numpy on an image's texels (rows bottom-up, as Blender stores them), in the texture's own
directions: the caller turns them into the world's by the mapping's z rotation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

LUMINANCE = np.array([0.2126, 0.7152, 0.0722], np.float32)  # Rec. 709, linear
# A texel belongs to a sun when it is at least this fraction of the brightest texel's luminance.
SUN_FRACTION_OF_PEAK = 0.01
# ... and such a connected spot becomes a lamp only when it is compact and holds a real share of the light:
# a bright but broad region (an overcast sky, a window) is sampled well by the importance map already, and
# a lamp is a disc, so only a spot of a few texels keeps its shape as one.
MIN_SUN_SHARE = 0.05  # a lamp costs ~10 % more CPU per sample: sunset.exr's 2.3 % spot is not worth one
MAX_SUN_SOLID_ANGLE = 0.002  # steradians, ~2.9 deg across; the real sun is 6.8e-5 sr
MAX_SUNS = 4  # of the bundled HDRIs, interior.exr has two such spots and night.exr three (street lamps)
SPOTS_EXAMINED = 16  # bright spots looked at, brightest first


@dataclass(frozen=True)
class HdriSun:
    """A sun (a compact bright spot) found in an HDRI, in the texture's directions (z up)."""

    direction: tuple[float, float, float]  # unit vector towards the sun
    irradiance_rgb: tuple[float, float, float]  # W/m^2 per channel at normal incidence, world strength 1
    angle: float  # angular diameter, radians
    share: float  # the sun's share of the image's light (luminance over the whole sphere)
    mask: np.ndarray  # [H, W] bool, the texels taken out
    fill: tuple[float, float, float]  # what they hold without the sun: the median of the texels around them


def texel_solid_angles(height: int, width: int) -> np.ndarray:
    """[H, 1] solid angle of one equirectangular texel per row (rows bottom-up: row 0 looks down)."""
    elevation = math.pi * ((np.arange(height) + 0.5) / height - 0.5)
    return ((2 * math.pi / width) * (math.pi / height) * np.cos(elevation))[:, None]


def texel_directions(height: int, width: int) -> np.ndarray:
    """[H, W, 3] direction of each texel centre as Cycles' equirectangular lookup maps it:
    u = 0.5 - atan2(y, x) / 2 pi, v = 0.5 + asin(z) / pi."""
    elevation = math.pi * ((np.arange(height) + 0.5) / height - 0.5)
    azimuth = math.pi * (1.0 - 2.0 * (np.arange(width) + 0.5) / width)
    ce = np.cos(elevation)[:, None]
    return np.stack(np.broadcast_arrays(ce * np.cos(azimuth)[None], ce * np.sin(azimuth)[None],
                                        np.sin(elevation)[:, None]), -1)


def _component(seed: tuple[int, int], candidates: np.ndarray) -> np.ndarray:
    """The texels of `candidates` 4-connected to `seed`, wrapping around in azimuth."""
    height, width = candidates.shape
    mask = np.zeros_like(candidates)
    stack = [seed]
    while stack:
        r, c = stack.pop()
        if mask[r, c] or not candidates[r, c]:
            continue
        mask[r, c] = True
        stack.extend((rr, cc % width) for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1))
                     if 0 <= rr < height)
    return mask


def _ring(mask: np.ndarray, width: int = 2) -> np.ndarray:
    """Texels within `width` of the mask (wrapping in azimuth) and not in it."""
    grown = mask.copy()
    for _ in range(width):
        step = grown.copy()
        step[1:] |= grown[:-1]
        step[:-1] |= grown[1:]
        step |= np.roll(grown, 1, axis=1) | np.roll(grown, -1, axis=1)
        grown = step
    return grown & ~mask


def find_suns(texels: np.ndarray) -> list[HdriSun]:
    """The suns of an HDRI given its texels [H, W, 3 or 4] (linear, rows bottom-up), brightest first: each
    a connected spot of texels >= SUN_FRACTION_OF_PEAK of the brightest, compact and holding at least
    MIN_SUN_SHARE of the light. Empty when there is none (a studio's broad softboxes, an overcast sky)."""
    rgb = np.asarray(texels, np.float64)[..., :3]
    height, width = rgb.shape[:2]
    luminance = rgb @ LUMINANCE
    omega = texel_solid_angles(height, width)
    total = float((luminance * omega).sum())
    if not np.isfinite(total) or total <= 0:
        return []
    candidates = luminance >= SUN_FRACTION_OF_PEAK * luminance.max()
    suns: list[HdriSun] = []
    for _ in range(SPOTS_EXAMINED):
        if len(suns) == MAX_SUNS or not candidates.any():
            break
        peak = np.unravel_index(int(np.argmax(np.where(candidates, luminance, -np.inf))), luminance.shape)
        mask = _component(peak, candidates)
        candidates &= ~mask
        sun = _as_sun(rgb, mask, omega, total)
        if sun is not None:
            suns.append(sun)
    return suns


def _as_sun(rgb: np.ndarray, mask: np.ndarray, omega: np.ndarray, total: float) -> HdriSun | None:
    """The lamp that carries the light of the spot `mask` above its surroundings, if it is one."""
    solid_angle = float((omega * mask).sum())
    if solid_angle > MAX_SUN_SOLID_ANGLE:
        return None
    fill = np.median(rgb[_ring(mask)], axis=0)
    excess = np.clip(rgb - fill, 0.0, None) * mask[..., None]
    power_rgb = (excess * omega[..., None]).sum((0, 1))
    share = float(power_rgb @ LUMINANCE) / total
    if share < MIN_SUN_SHARE:
        return None
    weights = (excess @ LUMINANCE) * omega
    direction = (texel_directions(*mask.shape) * weights[..., None]).sum((0, 1))
    direction /= np.linalg.norm(direction)
    angle = 2.0 * math.acos(max(-1.0, 1.0 - solid_angle / (2 * math.pi)))  # a cap of that solid angle
    return HdriSun(tuple(float(v) for v in direction), tuple(float(v) for v in power_rgb), angle, share, mask,
                   tuple(float(v) for v in fill))


def without_suns(texels: np.ndarray, suns: list[HdriSun]) -> np.ndarray:
    """The texels with each sun's replaced by its fill: the light its lamp does not carry."""
    out = np.array(texels, np.float32, copy=True)
    for sun in suns:
        out[sun.mask, :3] = sun.fill
    return out
