"""`eventkubric bench sensor`: the statistics come out at the known values of a synthetic stream (dead-time
Poisson background of known rate and refractory period, hot pixels, a polarity bias, a sweeping edge), and
the command sets a real fixture beside every preset."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from eventkubric.bench.sensor_stats import sensor_stats
from eventkubric.cli import main
from eventkubric.contract.conventions import EVENT_DTYPE
from eventkubric.dataset.import_recording import contract_order

WIDTH, HEIGHT = 64, 48
SECONDS = 60.0
RATE_HZ, REFRACTORY_US, ON_SHARE = 0.5, 300, 0.7
HOT = [(5, 7), (40, 30), (60, 2), (20, 33)]
HOT_RATE_HZ = 100.0
FIXTURE = Path(__file__).parents[1] / "dataset" / "data" / "real" / "imx636_class.raw"


def dead_time_poisson(rng: np.random.Generator, rate_hz: float, dead_us: int, seconds: float) -> np.ndarray:
    """Event times (µs) of a pixel firing at `rate_hz` with a dead time: intervals dead + Exp."""
    mean_free_us = 1e6 / rate_hz - dead_us
    count = int(seconds * rate_hz * 1.5) + 20
    t = np.cumsum(dead_us + rng.exponential(mean_free_us, count))
    return np.round(t[t < seconds * 1e6]).astype(np.int64)


def events_of(columns: list[tuple[np.ndarray, int, int, np.ndarray]]) -> np.ndarray:
    t = np.concatenate([c[0] for c in columns])
    events = np.empty(len(t), EVENT_DTYPE)
    events["t"] = t
    events["x"] = np.concatenate([np.full(len(c[0]), c[1]) for c in columns])
    events["y"] = np.concatenate([np.full(len(c[0]), c[2]) for c in columns])
    events["p"] = np.concatenate([c[3] for c in columns])
    return contract_order(events, WIDTH)


@pytest.fixture(scope="module")
def stream() -> np.ndarray:
    rng = np.random.default_rng(7)
    columns = []
    for y in range(HEIGHT - 8):  # the edge's rows carry signal only, so every interval keeps the dead time
        for x in range(WIDTH):
            rate = HOT_RATE_HZ if (x, y) in HOT else RATE_HZ
            t = dead_time_poisson(rng, rate, REFRACTORY_US, SECONDS)
            columns.append((t, x, y, np.where(rng.random(len(t)) < ON_SHARE, 1, -1)))
    return events_of(columns + edge())


def edge() -> list[tuple[np.ndarray, int, int, np.ndarray]]:
    """An edge sweeping the 8 bottom rows once a second, 1 px per ms: signal every neighbour supports."""
    t = lambda x: (np.arange(10) * 1_000_000 + x * 1000 + 500).astype(np.int64)  # noqa: E731
    return [(t(x), x, y, np.ones(10, np.int64)) for x in range(WIDTH) for y in range(HEIGHT - 8, HEIGHT)]


def test_background_refractory_hot_pixels_and_polarity_come_out_at_the_known_values(stream):
    stats = sensor_stats(stream, WIDTH, HEIGHT)
    # the swept rows, and the ~1 % of pixels where two neighbours' noise falls in one bin by chance
    assert stats["signal_pixel_share"] == pytest.approx(8 / HEIGHT + 0.01, abs=0.005)
    assert stats["background_rate_hz_per_pixel"] == pytest.approx(RATE_HZ, rel=0.03)
    assert stats["hot_pixel_share"] == pytest.approx(len(HOT) / (WIDTH * HEIGHT), rel=1e-3)
    assert stats["hot_pixel_rate_hz"] == pytest.approx(HOT_RATE_HZ, rel=0.05)
    assert REFRACTORY_US <= stats["interval_us"]["min"] <= REFRACTORY_US + 5  # the dead time, to the µs
    hot = np.isin(stream["y"].astype(int) * WIDTH + stream["x"], [y * WIDTH + x for x, y in HOT])
    background = sensor_stats(stream[~hot & (stream["y"] < HEIGHT - 8)], WIDTH, HEIGHT)["interval_us"]
    free_us = 1e6 / RATE_HZ - REFRACTORY_US  # quantiles of dead time + Exp(free)
    assert background["p1"] == pytest.approx(REFRACTORY_US - np.log(0.99) * free_us, rel=0.05)
    assert background["median"] == pytest.approx(REFRACTORY_US + np.log(2) * free_us, rel=0.03)
    assert stats["on_share"]["background"] == pytest.approx(ON_SHARE, abs=0.01)
    assert stats["event_rate_hz"]["mean"] == pytest.approx(len(stream) / SECONDS, rel=0.01)


def test_a_stream_without_noise_has_no_background_and_no_hot_pixels():
    stats = sensor_stats(events_of(edge()), WIDTH, HEIGHT)
    assert stats["background_rate_hz_per_pixel"] == 0 and stats["hot_pixel_share"] == 0
    assert stats["signal_event_share"] == 1 and stats["interval_us"]["min"] == 1_000_000


def test_bench_sensor_sets_a_real_recording_beside_every_preset(tmp_path, capfd):
    out = tmp_path / "sensor.json"
    assert main(["bench", "sensor", "--real", str(FIXTURE), "--json", "--quick", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["real"]["num_events"] == 34134 and result["real"]["size"] == [1280, 720]
    assert {"ideal", "davis346", "imx636"} <= set(result["presets"])
    assert set(result["verdict"]["imx636"]) == {"matches", "differs"}
    assert main(["bench", "sensor", "--json"]) == 2
    assert "needs --real FILE" in capfd.readouterr().err  # the bench runs in a child process
