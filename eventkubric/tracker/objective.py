"""The training objective as one module, so DDP wraps a single forward that returns every loss."""

from __future__ import annotations

import torch
from torch import nn

from eventkubric.tracker.config import LossConfig
from eventkubric.tracker.losses import (feature_alignment_loss, matching_loss, mirror_steps, track_loss,
                                        twin_descriptors, visibility_loss)
from eventkubric.tracker.variants import Tracker


class TrainingObjective(nn.Module):
    """forward(batch, align) -> {'total', 'track', 'visibility', 'alignment', 'matching'} scalar tensors.

    L = w_tp L_tp + w_vis L_vis + w_fa L_fa + w_m L_match. L_fa needs the batch's `twin_*` entries (the loader's
    time-inverted rotated twin); `align` False (before `fa_start_step`) or no twin leaves it at 0.
    The loader's `track_mask` (padded tracks) is honoured everywhere.
    """

    def __init__(self, tracker: Tracker, cfg: LossConfig) -> None:
        super().__init__()
        self.tracker = tracker
        self.cfg = cfg

    def forward(self, batch: dict, align: bool) -> dict[str, torch.Tensor]:
        queries, tracks, visibility = batch["queries"], batch["tracks"], batch["visibility"]
        track_mask = batch.get("track_mask")
        out = self.tracker.training_output(batch["representations"], queries, track_mask)
        losses = {"track": track_loss(out, tracks, visibility, queries, self.cfg.iteration_gamma, track_mask),
                  "visibility": visibility_loss(out, visibility, queries, track_mask)}
        if align and "twin_representations" in batch and self.cfg.alignment_weight > 0:
            twin_fmaps = self.tracker.encode(batch["twin_representations"])
            time_index = batch.get("twin_time_index")
            d, d_twin = twin_descriptors(out.fmaps, tracks, twin_fmaps, batch["twin_tracks"], time_index,
                                         self.tracker.descriptors)
            mask = (mirror_steps(visibility, time_index) > 0.5) & (batch["twin_visibility"] > 0.5)
            if track_mask is not None:
                mask &= track_mask[:, None, :] > 0.5
            losses["alignment"] = feature_alignment_loss(d, d_twin, mask)
        else:
            losses["alignment"] = tracks.new_zeros(())
        if self.cfg.matching_weight > 0:
            losses["matching"] = matching_loss(self.tracker.descriptors, out.fmaps, tracks, visibility, queries,
                                               self.cfg.matching_radius, self.tracker.cfg.match_temperature, self.tracker.stride,
                                               track_mask)
        else:
            losses["matching"] = tracks.new_zeros(())
        losses["total"] = (self.cfg.track_weight * losses["track"]
                           + self.cfg.visibility_weight * losses["visibility"]
                           + self.cfg.alignment_weight * losses["alignment"]
                           + self.cfg.matching_weight * losses["matching"])
        return losses
