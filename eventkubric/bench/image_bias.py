"""How far a render's images are from a converged render of the same frames: PSNR of the sRGB frames
and the mean brightness of the large flat areas.

PSNR alone hides a bias: a render a few per cent darker over the whole floor loses only a few dB, yet
every event the floor makes when the camera moves comes from a log-luminance edge that is off by that
much. So the floor is scored on its own: the mean linear luminance of its pixels (segment 0, facing up,
a finite distance — the dome is segment 0 too, but faces inwards) over the same in the converged render.
"""

from __future__ import annotations

import numpy as np

from eventkubric.bench.interpolator_scores import psnr

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])  # Rec. 709 weights of linear R, G, B
FLOOR_NORMAL_Z = 0.99  # a floor pixel's world normal points up within ~8 degrees
MAX_BRIGHTNESS_BIAS = 0.005  # issue 37: large flat areas within 0.5 % of the converged render
MIN_PSNR_DB = 40.0


def floor_mask(segmentation: np.ndarray, normals: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """[..., H, W] True on the floor: background segment, facing up, hit at a finite distance."""
    return (segmentation == 0) & (normals[..., 2] > FLOOR_NORMAL_Z) & np.isfinite(depth)


def luminance(radiance: np.ndarray) -> np.ndarray:
    return np.asarray(radiance, np.float64) @ LUMINANCE


def floor_brightness_ratio(radiance: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> float:
    """Mean floor luminance of `radiance` over that of `reference` (nan where there is no floor)."""
    if not mask.any():
        return float("nan")
    return float(luminance(radiance)[mask].mean() / max(luminance(reference)[mask].mean(), 1e-12))


def image_scores(rgb: np.ndarray, radiance: np.ndarray, reference_rgb: np.ndarray,
                 reference_radiance: np.ndarray, mask: np.ndarray) -> dict[str, float]:
    """PSNR (dB) of the sRGB frames, the floor's brightness ratio and share of the image, and whether
    both are within issue 37's bounds."""
    ratio = floor_brightness_ratio(radiance, reference_radiance, mask)
    score = {"psnr_db": round(psnr(rgb, reference_rgb, peak=255.0), 2),
             "floor_brightness_ratio": round(ratio, 4), "floor_share": round(float(mask.mean()), 3)}
    score["within_bounds"] = bool(score["psnr_db"] >= MIN_PSNR_DB
                                  and not abs(ratio - 1.0) > MAX_BRIGHTNESS_BIAS)
    return score
