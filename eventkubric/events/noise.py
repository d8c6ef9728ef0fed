"""v2e-style sensor non-idealities around the ideal ESIM pixel, each off when its rate/cutoff is 0.

- photoreceptor low-pass: a first-order filter (cutoff f_c, tau = 1 / (2 pi f_c)) on the log signal, solved
  exactly for input that is linear between frames (ESIM's own assumption), so the result does not depend on
  how finely the upsampler slices a ramp;
- leak events: the memorised reference level of each pixel drifts down by rate * C+ per second, which is
  the same as adding the ramp rate * C+ * t to the signal; each pixel starts at a random phase of its leak
  cycle so leak events are not synchronous over the array;
- shot noise: each pixel fires Poisson events of random polarity at a rate in Hz, independent of the
  signal; they leave the reference level untouched.
"""

from __future__ import annotations

import math

import numpy as np

from eventkubric.events.backend import Backend


class LowPass:
    """First-order low-pass of the per-pixel log signal, exact for piecewise-linear input."""

    def __init__(self, xp: Backend, cutoff_hz: float, t_us: int, first):
        self.xp = xp
        self.tau_us = 1e6 / (2.0 * math.pi * cutoff_hz)
        self.t_us = t_us
        self.input = xp.copy(first)
        self.state = xp.copy(first)

    def step(self, t_us: int, value):
        """Advance to t_us where the input is `value` (linear in between) and return the filtered signal."""
        h = (t_us - self.t_us) / self.tau_us
        decay = math.exp(-h)
        lag = -math.expm1(-h) / h  # how much of this interval's input change the output still lags
        self.state = value + (self.state - self.input) * decay - (value - self.input) * lag
        self.input = self.xp.copy(value)
        self.t_us = t_us
        return self.state


def leak_signal(signal, t_us: int, rate_hz: float, c_pos):
    """The log signal as seen against a reference that leaks down by rate_hz thresholds per second."""
    return signal + c_pos * (rate_hz * t_us * 1e-6)


def leak_phase(rng: np.random.Generator, size: int) -> np.ndarray:
    """Fraction of a leak cycle each pixel has already done at the first frame, uniform in [0, 1)."""
    return rng.random(size)


def shot_noise(rng: np.random.Generator, rate_hz: float, num_pixels: int, t0_us: int,
               t1_us: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(pixel index, t, polarity) of Poisson shot-noise events in (t0, t1] over the whole array.

    The superposition of independent per-pixel Poisson processes: one Poisson count for the array, then
    uniform pixels, times and polarities, which costs O(events) instead of O(pixels) per frame.
    """
    count = rng.poisson(rate_hz * num_pixels * (t1_us - t0_us) * 1e-6)
    pixels = rng.integers(0, num_pixels, count)
    times = rng.integers(t0_us + 1, t1_us + 1, count)
    polarity = rng.integers(0, 2, count).astype(np.int8) * 2 - 1
    return pixels, times, polarity.astype(np.int8)
