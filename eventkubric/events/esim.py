"""ESIM (Rebecq et al., CoRL 2018) as a streaming, vectorised simulator over log-intensity frames.

Per pixel, the first frame sets the reference level. Between two frames the log signal is taken to be
linear; when it ends k >= 1 whole thresholds beyond the reference (C+ above, C- below) the pixel emits k
events, the j-th at the time the line crosses reference +- j*C, and the reference moves by k*C. Crossing
times are computed in float64 and rounded to the nearest microsecond inside (t0, t1], so events of one
interval all come after those of the previous one. Within an interval events are ordered by time, ties
by raster pixel index (y * W + x), then by crossing order. A refractory period drops an event that comes
less than `refractory_us` after the pixel's last emitted event, but the reference still advances.

All per-pixel work is torch tensor arithmetic (CPU or CUDA); Python loops only run over frames and, with
a refractory period, over the crossing rank within one interval (a handful), never over pixels.
"""

from __future__ import annotations

import numbers
from collections.abc import Iterable

import numpy as np
import torch

from eventkubric.errors import ConfigError, InputError
from eventkubric.events import noise
from eventkubric.events.eventarray import EVENT_DTYPE, empty_events, make_events
from eventkubric.events.sensor import check_threshold, threshold_map

# A level reached up to float rounding (in units of the threshold) counts as crossed, so a frame exactly
# k thresholds from the reference fires k events instead of k-1 depending on the last bit.
CROSSING_TOLERANCE = 1e-9
MAX_SIDE = np.iinfo(np.uint16).max + 1  # x and y are stored as u2


def resolve_device(name: str | torch.device | None) -> torch.device:
    """'auto' -> CUDA when present, else CPU; 'gpu' demands CUDA; torch device strings pass through."""
    if isinstance(name, torch.device):
        return name
    if name in (None, "auto"):
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "gpu":
        if not torch.cuda.is_available():
            raise ConfigError("events.device is 'gpu' but torch sees no CUDA device; use 'auto' or 'cpu'")
        return torch.device("cuda")
    try:
        return torch.device(name)
    except RuntimeError:
        raise ConfigError(f"events.device '{name}' is not a device; use 'auto', 'cpu' or 'gpu'") from None


def _check_rate(name: str, value: float) -> float:
    value = float(value)
    if not value >= 0 or not np.isfinite(value):
        raise InputError(f"{name} must be a finite number >= 0 (0 disables it), got {value}")
    return value


def _timestamp(t_us) -> int:
    if isinstance(t_us, (numbers.Integral, np.integer)):
        return int(t_us)
    if isinstance(t_us, (numbers.Real, np.floating)) and float(t_us).is_integer():
        return int(t_us)
    raise InputError(f"timestamps must be whole microseconds (int64), got {t_us!r}")


class EventSimulator:
    """Feed (t_us, log frame [H, W]) pairs one at a time; each call returns the events of that interval.

    Memory is a few per-pixel float64 arrays, whatever the number of frames. The same frames give the same
    events whether fed here or through `simulate_events`, and (with the same seeded `rng`) the same noise.
    """

    def __init__(self, c_pos: float, c_neg: float, refractory_us: int = 0, *,
                 threshold_mismatch_sigma: float = 0.0, leak_rate_hz: float = 0.0,
                 shot_noise_rate_hz: float = 0.0, lowpass_cutoff_hz: float = 0.0,
                 rng: np.random.Generator | None = None, device: str | torch.device | None = "auto"):
        self.c_pos = check_threshold("C+", c_pos)
        self.c_neg = check_threshold("C-", c_neg)
        if not isinstance(refractory_us, (numbers.Integral, np.integer)) or refractory_us < 0:
            raise InputError(f"refractory period must be a whole number of microseconds >= 0, "
                             f"got {refractory_us!r}")
        self.refractory_us = int(refractory_us)
        self.mismatch_sigma = _check_rate("threshold mismatch sigma", threshold_mismatch_sigma)
        self.leak_rate_hz = _check_rate("leak rate", leak_rate_hz)
        self.shot_noise_rate_hz = _check_rate("shot noise rate", shot_noise_rate_hz)
        self.lowpass_cutoff_hz = _check_rate("low-pass cutoff", lowpass_cutoff_hz)
        noisy = self.mismatch_sigma or self.leak_rate_hz or self.shot_noise_rate_hz
        if noisy and rng is None:
            raise InputError("sensor noise options need a seeded numpy Generator; pass rng=stage_rng(...)")
        self.rng = rng
        self.device = resolve_device(device)
        self.shape: tuple[int, int] | None = None
        self.t_us: int | None = None

    # -- public -------------------------------------------------------------------------------------
    def feed(self, t_us: int, log_frame: np.ndarray | torch.Tensor) -> np.ndarray:
        """Advance to the frame at t_us; returns the events in (previous t, t_us] (none for the first)."""
        t_us = _timestamp(t_us)
        frame = self._as_signal(log_frame)
        if self.t_us is None:
            self._start(t_us, frame)
            return empty_events()
        if t_us <= self.t_us:
            raise InputError(f"frame timestamps must increase strictly: got {t_us} us after {self.t_us} us")
        signal = self._signal(t_us, frame)
        pixels, times, polarity = self._crossings(signal, t_us)
        if self.shot_noise_rate_hz:
            shot = noise.shot_noise(self.rng, self.shot_noise_rate_hz, self._size, self.t_us, t_us)
            pixels, times, polarity = (np.concatenate(pair) for pair in zip((pixels, times, polarity), shot))
        self._previous = signal
        self.t_us = t_us
        order = np.lexsort((pixels, times))  # stable: same pixel and time keep crossing order
        pixels, times, polarity = pixels[order], times[order], polarity[order]
        width = self.shape[1]
        return make_events(pixels % width, pixels // width, times, polarity)

    # -- state --------------------------------------------------------------------------------------
    def _as_signal(self, log_frame) -> torch.Tensor:
        frame = torch.as_tensor(log_frame) if isinstance(log_frame, torch.Tensor) else \
            torch.from_numpy(np.array(log_frame, dtype=np.float64))  # a copy: callers may reuse buffers
        if frame.ndim != 2:
            raise InputError(f"log frames must be 2-D [H, W], got shape {tuple(frame.shape)}")
        if self.shape is not None and tuple(frame.shape) != self.shape:
            raise InputError(f"frame shape changed mid-stream from {self.shape} to {tuple(frame.shape)}; "
                             f"every frame of a sample must have the same size")
        if max(frame.shape) > MAX_SIDE or min(frame.shape) < 1:
            raise InputError(f"frame shape {tuple(frame.shape)} is outside 1..{MAX_SIDE} pixels per side")
        self.shape = tuple(int(side) for side in frame.shape)
        frame = frame.to(device=self.device, dtype=torch.float64, copy=True).reshape(-1)
        if not bool(torch.isfinite(frame).all()):
            raise InputError("log frame holds NaN or infinite values; intensities must be finite and >= 0 "
                             "(use linear_to_log with eps > 0)")
        return frame

    def _start(self, t_us: int, frame: torch.Tensor) -> None:
        """First frame: per-pixel thresholds, filters and reference levels."""
        self._size = frame.numel()
        as_tensor = lambda a: torch.as_tensor(a, dtype=torch.float64, device=self.device)  # noqa: E731
        self._c_pos = as_tensor(threshold_map(self.rng, self.c_pos, self.mismatch_sigma, self._size))
        self._c_neg = as_tensor(threshold_map(self.rng, self.c_neg, self.mismatch_sigma, self._size))
        self._lowpass = (noise.LowPass(self.lowpass_cutoff_hz, t_us, frame)
                         if self.lowpass_cutoff_hz else None)
        signal = self._signal(t_us, frame)
        self._reference = signal.clone()
        if self.leak_rate_hz:
            self._reference -= as_tensor(noise.leak_phase(self.rng, self._size)) * self._c_pos
        self._previous = signal
        self._last_event = torch.full((self._size,), torch.iinfo(torch.int64).min // 2, dtype=torch.int64,
                                      device=self.device) if self.refractory_us else None
        self.t_us = t_us

    def _signal(self, t_us: int, frame: torch.Tensor) -> torch.Tensor:
        """The log signal the comparator sees: low-passed, then against a leaking reference."""
        if self._lowpass is not None and self.t_us is not None:
            frame = self._lowpass.step(t_us, frame)
        if self.leak_rate_hz:
            frame = noise.leak_signal(frame, t_us, self.leak_rate_hz, self._c_pos)
        return frame

    # -- events -------------------------------------------------------------------------------------
    def _crossings(self, signal: torch.Tensor, t1: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Threshold crossings in (self.t_us, t1] as numpy (pixel, t, polarity), pixel-major order."""
        diff = signal - self._reference
        rising = diff >= 0
        threshold = torch.where(rising, self._c_pos, self._c_neg)
        counts = torch.floor(diff.abs() / threshold + CROSSING_TOLERANCE)
        pixels = torch.nonzero(counts).squeeze(1)
        if pixels.numel() == 0:
            return np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0, np.int8)
        counts = counts[pixels].to(torch.int64)
        step = torch.where(rising[pixels], threshold[pixels], -threshold[pixels])
        start_level = self._reference[pixels]
        self._reference[pixels] = start_level + counts * step

        first = torch.cumsum(counts, 0) - counts  # index of each pixel's first event
        total = int(counts.sum())
        rank = torch.arange(1, total + 1, device=self.device) - torch.repeat_interleave(first, counts)
        event_pixel = torch.repeat_interleave(pixels, counts)
        event_step = torch.repeat_interleave(step, counts)
        level = torch.repeat_interleave(start_level, counts) + rank * event_step
        before, after = self._previous[event_pixel], signal[event_pixel]
        span = after - before
        fraction = torch.where(span != 0, (level - before) / torch.where(span != 0, span, 1.0), 1.0)
        t0 = self.t_us
        exact = t0 + fraction.clamp(0.0, 1.0) * float(t1 - t0)
        times = torch.round(exact).to(torch.int64).clamp(t0 + 1, t1)
        polarity = torch.where(event_step > 0, 1, -1).to(torch.int8)
        if self.refractory_us:
            keep = self._refractory(pixels, counts, first, times)
            event_pixel, times, polarity = event_pixel[keep], times[keep], polarity[keep]
        return event_pixel.cpu().numpy(), times.cpu().numpy(), polarity.cpu().numpy()

    def _refractory(self, pixels: torch.Tensor, counts: torch.Tensor, first: torch.Tensor,
                    times: torch.Tensor) -> torch.Tensor:
        """Mask of events at least refractory_us after their pixel's previous emitted event."""
        keep = torch.empty_like(times, dtype=torch.bool)
        last = self._last_event[pixels]
        for rank in range(int(counts.max())):  # crossing rank inside the interval, not pixels
            live = counts > rank
            index = first[live] + rank
            emitted = times[index] - last[live] >= self.refractory_us
            keep[index] = emitted
            last[live] = torch.where(emitted, times[index], last[live])
        self._last_event[pixels] = last
        return keep


def simulate_events(log_frames: np.ndarray | torch.Tensor, timestamps_us: Iterable[int], c_pos: float,
                    c_neg: float, refractory_us: int = 0, **options) -> np.ndarray:
    """Batch ESIM over log frames [T, H, W] at integer-microsecond timestamps [T]; events sorted by t.

    `options` are EventSimulator's keyword arguments (noise models, rng, device).
    """
    if log_frames.ndim != 3:
        raise InputError(f"log_frames must be [T, H, W], got shape {tuple(log_frames.shape)}")
    timestamps = np.asarray(timestamps_us)
    if timestamps.shape != (log_frames.shape[0],):
        raise InputError(f"need one timestamp per frame: {log_frames.shape[0]} frames, "
                         f"timestamps of shape {timestamps.shape}")
    simulator = EventSimulator(c_pos, c_neg, refractory_us, **options)
    chunks = [simulator.feed(t, frame) for t, frame in zip(timestamps.tolist(), log_frames)]
    return np.concatenate(chunks) if chunks else np.empty(0, dtype=EVENT_DTYPE)
