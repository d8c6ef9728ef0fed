"""Event streams for the codec tests: the project's ESIM on an analytic moving texture."""

import numpy as np

from eventkubric.events.esim import simulate_events


def esim_stream(width, height):
    """The project's ESIM on a band-limited texture panning at 1 px/ms for 64 ms: edges fire each pixel they
    cross several times, as in a rendered clip."""
    rng = np.random.default_rng(5)
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    waves = [(rng.uniform(0, 2 * np.pi), rng.uniform(7, 30), rng.uniform(0, 2 * np.pi)) for _ in range(12)]
    times = np.arange(0, 64_001, 250)
    frames = np.stack([sum(0.3 * np.sin(2 * np.pi * ((x - t / 1000) * np.cos(a) + y * np.sin(a)) / length + phase)
                           for a, length, phase in waves) for t in times])
    return simulate_events(frames.astype(np.float32), times, 0.2, 0.2)
