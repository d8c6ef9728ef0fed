"""`eventkubric bench sensor --real FILE --json`: a real recording's sensor statistics (`sensor_stats`)
beside those of every camera preset (`events.sensor`) on a generated scene of comparable activity.

The scene: a texture drifting behind a fixed window over a static grey background, so the pixels
outside the window carry no signal and show the preset's background activity alone, as the quiet pixels
of the recording do. The window covers the recording's share of signal pixels (at least MIN_WINDOW_SHARE)
and the texture drifts at the speed that makes the ideal sensor's signal rate per signal pixel the
recording's (calibrated in one ideal run: the rate is proportional to the speed). Every preset then sees
the same frames. Each statistic is compared with the recording's: rates, intervals and the hot-pixel
share match within a factor MATCH_FACTOR, polarity shares within MATCH_SHARE. The ideal sensor makes
no noise, so what the method counts as its background (slow signal that no neighbour supports) is the
method's floor on that scene, reported as `scene.method_floor`: a real background rate near it is not
measured, only bounded.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterator

import numpy as np

from eventkubric.bench.events_in_memory import EventsInMemory
from eventkubric.bench.sensor_stats import sensor_stats
from eventkubric.config.events import sensor_preset_names
from eventkubric.config.settings import load_config
from eventkubric.contract.event_window import read_events
from eventkubric.contract.recording import is_recording
from eventkubric.contract.sample_file import open_sample
from eventkubric.contract.schema import ATTR
from eventkubric.dataset.import_formats import read_recording
from eventkubric.dataset.import_recording import contract_order
from eventkubric.seeding import stage_rng

SIZE = (160, 120)
QUICK_SIZE = (64, 48)
MAX_SECONDS, QUICK_SECONDS = 2.5, 0.1
MAX_FRAMES = 4000
MIN_WINDOW_SHARE = 0.02
CALIBRATION_SPEED = 200.0  # px/s of the ideal run that sets the speed
SPEED_RANGE = (5.0, 20000.0)
MATCH_FACTOR, MATCH_SHARE = 2.0, 0.05
COMPARED = {"background_rate_hz_per_pixel": "factor", "hot_pixel_share": "factor", "interval_us.min": "factor",
            "interval_us.p1": "factor", "interval_us.median": "factor", "on_share.all": "share",
            "on_share.background": "share", "signal_rate_hz_per_signal_pixel": "factor"}


def real_events(path: Path) -> tuple[np.ndarray, int, int, str]:
    """A recording's events in the contract's order with its size: an imported sample, or any file
    `eventkubric import` reads."""
    if path.suffix == ".h5":
        with open_sample(path) as h5:
            if is_recording(h5):
                return read_events(h5), int(h5.attrs[ATTR.width]), int(h5.attrs[ATTR.height]), path.name
    recording = read_recording(path)
    return contract_order(recording.events, recording.width), recording.width, recording.height, path.name


def drifting_window(width: int, height: int, share: float, speed_px_s: float, seconds: float,
                    seed: int = 0) -> Iterator[tuple[int, np.ndarray]]:
    """(t_us, linear radiance [H, W, 3]) of the scene: grey 0.5 outside a centred window of `share` of
    the pixels, inside it a random texture drifting right at `speed_px_s`, at most 1 px per frame."""
    rng = np.random.default_rng(seed)
    side = np.sqrt(max(share, MIN_WINDOW_SHARE))
    h, w = max(2, int(round(height * side))), max(2, int(round(width * side)))
    top, left = (height - h) // 2, (width - w) // 2
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    waves = [(rng.uniform(0.1, 0.6), rng.uniform(-0.3, 0.3), rng.uniform(0, 2 * np.pi)) for _ in range(4)]
    step_us = int(np.clip(1e6 / speed_px_s, seconds * 1e6 / MAX_FRAMES, 1000))
    radiance = np.full((height, width, 3), 0.5, np.float32)
    for t_us in range(0, int(seconds * 1e6) + 1, step_us):
        shift = speed_px_s * t_us / 1e6
        texture = 0.5 + sum(0.1 * np.sin(fx * (x - shift) + fy * y + phase) for fx, fy, phase in waves)
        radiance[top:top + h, left:left + w] = texture[..., None]
        yield t_us, radiance.copy()


def preset_events(name: str, scene: dict[str, Any]) -> np.ndarray:
    """The preset's events on the scene (its thresholds and noise drawn from a fixed generator)."""
    cfg = load_config("smoke", overrides=[f"events.sensor={name}"])
    frames = drifting_window(scene["width"], scene["height"], scene["window_share"], scene["speed_px_s"],
                             scene["seconds"])
    events, _, _ = EventsInMemory("cpu").run(frames, cfg, stage_rng(0, 0, "events"))
    return events


def lookup(stats: dict[str, Any], key: str) -> Any:
    for part in key.split("."):
        stats = stats.get(part) if isinstance(stats, dict) else None
    return stats


def compare(real: dict[str, Any], simulated: dict[str, Any]) -> dict[str, Any]:
    """Each compared statistic: both values, their ratio and whether they match (module docstring)."""
    out = {}
    for key, rule in COMPARED.items():
        a, b = lookup(real, key), lookup(simulated, key)
        if a is None or b is None:
            out[key] = {"real": a, "preset": b, "match": None}
            continue
        if rule == "share":
            match = abs(a - b) <= MATCH_SHARE
        else:
            match = (a == b == 0) or (min(a, b) > 0 and max(a, b) / min(a, b) <= MATCH_FACTOR)
        out[key] = {"real": a, "preset": b, "ratio": round(b / a, 3) if a else None, "match": bool(match)}
    return out


def run_benchmark(real: str | Path, quick: bool = False) -> dict[str, Any]:
    events, width, height, name = real_events(Path(real))
    measured = sensor_stats(events, width, height)
    size, seconds = (QUICK_SIZE, QUICK_SECONDS) if quick else (SIZE, MAX_SECONDS)
    scene = {"width": size[0], "height": size[1], "seconds": min(seconds, measured["duration_s"]),
             "window_share": max(measured["signal_pixel_share"], MIN_WINDOW_SHARE),
             "speed_px_s": CALIBRATION_SPEED}
    calibration = sensor_stats(preset_events("ideal", scene), *size)
    scale = measured["signal_rate_hz_per_signal_pixel"] / max(calibration["signal_rate_hz_per_signal_pixel"], 1e-9)
    scene["speed_px_s"] = float(np.clip(CALIBRATION_SPEED * scale, *SPEED_RANGE))
    presets = {}
    for preset in sensor_preset_names():
        stats = sensor_stats(preset_events(preset, scene), *size)
        presets[preset] = {"stats": stats, "vs_real": compare(measured, stats)}
    floor = presets["ideal"]["stats"]
    scene["method_floor"] = {key: lookup(floor, key) for key in ("background_rate_hz_per_pixel", "hot_pixel_share")}
    return {"real": {"file": name, **measured}, "scene": scene, "presets": presets,
            "verdict": {p: {"matches": sorted(k for k, v in r["vs_real"].items() if v["match"]),
                            "differs": sorted(k for k, v in r["vs_real"].items() if v["match"] is False)}
                        for p, r in presets.items()},
            "method": "eventkubric.bench.sensor and eventkubric.bench.sensor_stats docstrings; docs/events.md"}
