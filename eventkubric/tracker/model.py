"""ETAP-style point tracker: event-stack encoder, correlation tokens, iterative transformer updates.

Tracks are refined over sliding windows of `window` steps moved by `stride`; the overlapping steps of a
window start from the previous window's estimates (positions, visibility, descriptors), so long sequences
are tracked with bounded memory. Queries may start at any step: a track joins the first window that
contains its query step and is kept out of point attention until then.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from eventkubric.errors import InputError
from eventkubric.tracker.alignment import FEATURES, INPUT, align, input_pyramid, templates
from eventkubric.tracker.config import ModelConfig
from eventkubric.tracker.embeddings import fourier_features, sincos_1d, sincos_2d
from eventkubric.tracker.encoder import LocalEncoder, WideEncoder, feature_pyramid
from eventkubric.tracker.feature_sampling import (correlation, expected_offsets, match_probabilities, sample_features,
                                                  similarity_inputs)
from eventkubric.tracker.trajectory import fit_paths
from eventkubric.tracker.transformer import UpdateTransformer


CHAIN_PASSES = 3  # re-centrings per step of the chained start (one left 1.1 px on the analytic check, three 0.7)


@dataclass
class WindowOutput:
    """One window's estimates: per-iteration tracks [B, S, N, 2] and final visibility logits [B, S, N]."""

    start: int
    tracks: list[torch.Tensor]
    visibility_logits: torch.Tensor
    active: torch.Tensor  # [B, N] tracks whose query step lies at or before this window's last step
    descriptors: torch.Tensor  # [B, S, N, D] final descriptors (detached), carried into the next window


@dataclass
class TrackerOutput:
    """Whole-sequence tracks [B, T, N, 2] and visibility logits [B, T, N], plus what the losses need."""

    tracks: torch.Tensor
    visibility_logits: torch.Tensor
    windows: list[WindowOutput]
    fmaps: torch.Tensor  # [B, T, D, h, w] stride-4 features


def window_starts(num_steps: int, window: int, stride: int) -> list[int]:
    """Start steps of the sliding windows; the last one may run past the end (padded by repetition)."""
    if num_steps <= window:
        return [0]
    return [i * stride for i in range(math.ceil((num_steps - window) / stride) + 1)]


class EtapStyleTracker(nn.Module):
    """forward(representations [B, T, C, H, W], queries [B, N, 3] as (t, x, y)) -> TrackerOutput."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        d, h = cfg.feature_dim, cfg.hidden_dim
        self.stride = cfg.feature_stride
        self.encoder = (LocalEncoder(cfg.in_channels, cfg.encoder_width, d, self.stride) if cfg.encoder == "local"
                        else WideEncoder(cfg.in_channels, cfg.encoder_width, d))
        corr_dim = cfg.pyramid_levels * (2 * cfg.corr_radius + 1) ** 2
        disp_dim = 2 * (2 * cfg.displacement_frequencies + 1)
        self.token_proj = nn.Linear(disp_dim + 2 * corr_dim + d + 1, h)
        self.transformer = UpdateTransformer(h, cfg.num_heads, cfg.mlp_ratio, cfg.num_blocks,
                                             cfg.num_virtual_tracks)
        self.out_norm = nn.LayerNorm(h)
        self.head = nn.Linear(h, 2 + d)
        nn.init.normal_(self.head.weight, std=0.01)
        nn.init.zeros_(self.head.bias)
        self.desc_update = nn.Sequential(nn.LayerNorm(d), nn.Linear(d, d), nn.GELU())
        self.vis_head = nn.Linear(d, 1)

    def encode(self, representations: torch.Tensor) -> torch.Tensor:
        """[B, T, C, H, W] -> stride-4 features [B, T, D, h, w]."""
        b, t = representations.shape[:2]
        fmaps = self.encoder(representations.flatten(0, 1))
        return fmaps.reshape(b, t, *fmaps.shape[1:])

    def _check_inputs(self, representations: torch.Tensor, queries: torch.Tensor) -> None:
        if representations.dim() != 5 or representations.shape[2] != self.cfg.in_channels:
            raise InputError(f"representations must be [B, T, {self.cfg.in_channels}, H, W], got "
                             f"{list(representations.shape)}; set model.in_channels to the loader's C")
        if queries.dim() != 3 or queries.shape[-1] != 3 or queries.shape[0] != representations.shape[0]:
            raise InputError(f"queries must be [B, N, 3] as (t, x, y), got {list(queries.shape)}")

    def forward(self, representations: torch.Tensor, queries: torch.Tensor, iterations: int | None = None,
                fmaps: torch.Tensor | None = None, track_mask: torch.Tensor | None = None) -> TrackerOutput:
        """`track_mask` [B, N] (the loader's padding mask): padded tracks take no part in point attention."""
        self._check_inputs(representations, queries)
        cfg = self.cfg
        iterations = iterations or (cfg.train_iterations if self.training else cfg.eval_iterations)
        fmaps = self.encode(representations) if fmaps is None else fmaps
        b, t = fmaps.shape[:2]
        n = queries.shape[1]
        q_t = queries[..., 0].round().long().clamp(0, t - 1)
        q_xy = queries[..., 1:]
        real = torch.ones_like(q_t, dtype=torch.bool) if track_mask is None else track_mask > 0.5
        at_query = self.descriptors(fmaps, q_xy[:, None].expand(b, t, n, 2))  # [B, T, N, D]
        query_desc = at_query.gather(1, q_t[:, None, :, None].expand(b, 1, n, at_query.shape[-1]))[:, 0]

        tracks = q_xy[:, None].repeat(1, t, 1, 1)
        vis_logits = torch.zeros(b, t, n, device=fmaps.device, dtype=fmaps.dtype)
        windows: list[WindowOutput] = []
        aligns_input = cfg.align_on == "input" and cfg.chain in ("lk", "both")
        inputs = input_pyramid(representations, INPUT.levels) if aligns_input else None
        for start in window_starts(t, cfg.window, cfg.stride):
            previous = windows[-1] if windows else None
            window = self._track_window(fmaps, start, q_t, q_xy, query_desc, previous, iterations, real, inputs)
            windows.append(window)
            stop = min(start + cfg.window, t)
            keep = window.active[:, None, :]
            tracks[:, start:stop] = torch.where(keep[..., None], window.tracks[-1][:, :stop - start],
                                                tracks[:, start:stop])
            vis_logits[:, start:stop] = torch.where(keep, window.visibility_logits[:, :stop - start],
                                                    vis_logits[:, start:stop])
        before_query = torch.arange(t, device=fmaps.device)[None, :, None] < q_t[:, None, :]
        tracks = torch.where(before_query[..., None], q_xy[:, None], tracks)
        return TrackerOutput(tracks, vis_logits, windows, fmaps)

    def training_output(self, representations: torch.Tensor, queries: torch.Tensor,
                        track_mask: torch.Tensor | None = None) -> TrackerOutput:
        """What the training objective reads (the interface both model variants offer)."""
        return self(representations, queries, track_mask=track_mask)

    def descriptors(self, fmaps: torch.Tensor, xy: torch.Tensor) -> torch.Tensor:
        """Features [B, T, N, D] at pixel positions xy [B, T, N, 2], read as the tracker reads them."""
        return sample_features(fmaps, xy, self.stride)

    def _initial_state(self, start: int, q_t: torch.Tensor, q_xy: torch.Tensor, query_desc: torch.Tensor,
                       previous: WindowOutput | None):
        """Positions, visibility probabilities and descriptors a window starts from."""
        s, stride = self.cfg.window, self.cfg.stride
        b, n = q_t.shape
        coords = q_xy[:, None].expand(b, s, n, 2)
        vis = torch.ones(b, s, n, device=q_xy.device, dtype=q_xy.dtype)
        desc = query_desc[:, None].expand(b, s, n, query_desc.shape[-1])
        if previous is not None:
            prev_desc = previous.descriptors
            carried = previous.active[:, None, :]
            prev_xy = previous.tracks[-1].detach()
            overlap = s - stride
            new_xy = torch.cat([prev_xy[:, stride:], prev_xy[:, -1:].expand(b, stride, n, 2)], dim=1)
            prev_vis = torch.sigmoid(previous.visibility_logits.detach())
            new_vis = torch.cat([prev_vis[:, stride:], prev_vis[:, -1:].expand(b, stride, n)], dim=1)
            new_desc = torch.cat([prev_desc[:, stride:], desc[:, overlap:]], dim=1)
            coords = torch.where(carried[..., None], new_xy, coords)
            vis = torch.where(carried, new_vis, vis)
            desc = torch.where(carried[..., None], new_desc, desc)
        steps = torch.arange(start, start + s, device=q_xy.device)
        before = steps[None, :, None] < q_t[:, None, :]
        coords = torch.where(before[..., None], q_xy[:, None], coords)
        return coords, vis, desc

    def _chain(self, pyramid: list[torch.Tensor], coords: torch.Tensor, template: torch.Tensor, scale: float,
               start: int, first: int, q_t: torch.Tensor, inputs: list[torch.Tensor] | None) -> torch.Tensor:
        """Start each window step where the features match, step by step from `first` on: what a point
        moves between two steps lies within reach even when what it moves over a window does not. Steps at
        or before a track's query keep their position.
        """
        cfg = self.cfg
        coords = coords.detach().clone()
        with torch.no_grad():
            for step in range(first, cfg.window):
                xy = self._chain_step(pyramid, coords[:, step - 1:step], template, scale, step, inputs)
                after_query = (start + step > q_t)[:, None, :, None]
                coords[:, step:step + 1] = torch.where(after_query, xy, coords[:, step:step + 1])
        return coords

    def _chain_step(self, pyramid: list[torch.Tensor], xy: torch.Tensor, template: torch.Tensor, scale: float,
                    step: int, inputs: list[torch.Tensor] | None) -> torch.Tensor:
        """Step `step`'s start from step - 1's estimate xy [B, 1, N, 2].

        "lk": the step before's feature patch at xy aligned on this step's features (alignment.py, frame to
        frame as Lucas-Kanade tracks). "softmax": xy moved by the finest level's expected offset against the
        query's template, re-centred CHAIN_PASSES times. "both": each track takes whichever of the two
        places matches the query's template better there: Lucas-Kanade follows motion the correlation's
        mean offset shrinks, and the query's match stops the drift that frame-to-frame alignment adds.
        `inputs` (the window's `input_pyramid`, `model.align_on = "input"`): Lucas-Kanade aligns those
        instead of the features, at OpenCV's reach.
        """
        cfg = self.cfg
        if cfg.chain in ("lk", "both"):
            source, stride, reach = (pyramid, self.stride, FEATURES) if inputs is None else (inputs, 1, INPUT)
            before = templates([level[:, step - 1:step] for level in source], xy, stride, reach)
            aligned = align([level[:, step:step + 1] for level in source], xy, before, stride, reach)
            if cfg.chain == "lk":
                return aligned
        for _ in range(CHAIN_PASSES):
            corr = correlation([pyramid[0][:, step:step + 1]], xy, template[:, step:step + 1],
                               cfg.corr_radius, self.stride, scale)
            match = match_probabilities(corr, 1, cfg.match_temperature)
            xy = xy + expected_offsets(match, 1, cfg.corr_radius, self.stride)[..., 0, :]
        if cfg.chain == "both":
            here, query = pyramid[0][:, step:step + 1], template[:, step:step + 1]
            aligned_matches_better = ((sample_features(here, aligned, self.stride) * query).sum(-1, keepdim=True)
                                      > (sample_features(here, xy, self.stride) * query).sum(-1, keepdim=True))
            return torch.where(aligned_matches_better, aligned, xy)
        return xy

    def _smooth(self, coords: torch.Tensor, start: int, num_steps: int, q_t: torch.Tensor,
                q_xy: torch.Tensor) -> torch.Tensor:
        degree = self.cfg.trajectory_degree
        return fit_paths(coords, q_t, q_xy, start, num_steps - 1, degree) if degree else coords

    def _track_window(self, fmaps: torch.Tensor, start: int, q_t: torch.Tensor, q_xy: torch.Tensor,
                      query_desc: torch.Tensor, previous: WindowOutput | None, iterations: int,
                      real: torch.Tensor, inputs: list[torch.Tensor] | None) -> WindowOutput:
        cfg = self.cfg
        b, t = fmaps.shape[:2]
        s = cfg.window
        frames = torch.arange(start, start + s, device=fmaps.device).clamp(max=t - 1)
        win = fmaps[:, frames]
        pyramid = [level.reshape(b, s, *level.shape[1:])
                   for level in feature_pyramid(win.flatten(0, 1), cfg.pyramid_levels)]
        active = (q_t < start + s) & real
        coords, vis, desc = self._initial_state(start, q_t, q_xy, query_desc, previous)
        first = 1 if previous is None else s - cfg.stride
        # matched against the query's own descriptor: the refined one (tokens, visibility) drifts with
        # every iteration, and matching it moved points off by 0.2-0.3 px on the analytic check
        pyramid, template, scale = similarity_inputs(pyramid, query_desc[:, None].expand_as(desc),
                                                     cfg.correlation == "cosine")
        window_inputs = None if inputs is None else [level[:, frames] for level in inputs]
        coords = self._smooth(self._chain(pyramid, coords, template, scale, start, first, q_t, window_inputs),
                              start, t, q_t, q_xy)
        time_code = sincos_1d(torch.arange(s, device=fmaps.device), cfg.hidden_dim)[None, :, None]
        estimates = []
        for _ in range(iterations):
            coords = coords.detach()
            corr = correlation(pyramid, coords, template, cfg.corr_radius, self.stride, scale)
            match = match_probabilities(corr, cfg.pyramid_levels, cfg.match_temperature)
            disp = fourier_features(coords - coords[:, :1], cfg.displacement_frequencies)
            tokens = self.token_proj(torch.cat([disp, corr, match, desc, vis[..., None]], dim=-1))
            tokens = tokens + sincos_2d(coords, cfg.hidden_dim) + time_code
            out = self.transformer(tokens.transpose(1, 2), active).transpose(1, 2)
            delta = self.head(self.out_norm(out))
            # each iteration moves a point to where its descriptor matches at the finest level; the
            # transformer's delta corrects that (a learnt gain shrank to 0.2-0.4 and lost 0.2-0.3 px)
            if cfg.iteration_peak:
                coords = coords + expected_offsets(match, cfg.pyramid_levels, cfg.corr_radius, self.stride)[..., 0, :]
            coords = self._smooth(coords + delta[..., :2], start, t, q_t, q_xy)
            desc = desc + self.desc_update(delta[..., 2:])
            logits = self.vis_head(desc).squeeze(-1)
            vis = torch.sigmoid(logits).detach()
            estimates.append(coords)
        return WindowOutput(start, estimates, logits, active, desc.detach())


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
