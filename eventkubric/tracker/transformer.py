"""Update transformer: attention across time per track, and across tracks through learned virtual tracks.

Attending across N points costs O(N^2); routing it through K << N virtual tracks (points -> virtual,
virtual self-attention, virtual -> points) costs O(N K) and keeps thousands of queries affordable.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class AttentionBlock(nn.Module):
    """Pre-norm multi-head (cross-)attention followed by an MLP, both residual."""

    def __init__(self, dim: int, heads: int, mlp_ratio: float) -> None:
        super().__init__()
        self.heads = heads
        self.norm_q = nn.LayerNorm(dim)
        self.norm_kv = nn.LayerNorm(dim)
        self.q = nn.Linear(dim, dim)
        self.kv = nn.Linear(dim, 2 * dim)
        self.proj = nn.Linear(dim, dim)
        hidden = int(dim * mlp_ratio)
        self.mlp = nn.Sequential(nn.LayerNorm(dim), nn.Linear(dim, hidden), nn.GELU(), nn.Linear(hidden, dim))

    def forward(self, x: torch.Tensor, context: torch.Tensor | None = None,
                key_mask: torch.Tensor | None = None) -> torch.Tensor:
        """x [B, L, D] attends to context [B, M, D] (itself when None); key_mask [B, M] True = attend."""
        context = x if context is None else context
        b, length, dim = x.shape
        q = self.q(self.norm_q(x)).reshape(b, length, self.heads, -1).transpose(1, 2)
        k, v = self.kv(self.norm_kv(context)).reshape(b, context.shape[1], 2, self.heads, -1).unbind(2)
        mask = None if key_mask is None else key_mask[:, None, None, :]
        attended = F.scaled_dot_product_attention(q, k.transpose(1, 2), v.transpose(1, 2), attn_mask=mask)
        x = x + self.proj(attended.transpose(1, 2).reshape(b, length, dim))
        return x + self.mlp(x)


class PointAttention(nn.Module):
    """Exchange between the tracks of one time step through K learned virtual tracks."""

    def __init__(self, dim: int, heads: int, mlp_ratio: float, num_virtual: int) -> None:
        super().__init__()
        self.virtual = nn.Parameter(torch.randn(num_virtual, dim) * 0.02)
        self.gather = AttentionBlock(dim, heads, mlp_ratio)
        self.mix = AttentionBlock(dim, heads, mlp_ratio)
        self.scatter = AttentionBlock(dim, heads, mlp_ratio)

    def forward(self, points: torch.Tensor, active: torch.Tensor) -> torch.Tensor:
        """points [B', N, D], active [B', N] (tracks whose query has not come yet are not read)."""
        virtual = self.virtual.expand(points.shape[0], -1, -1)
        any_active = active.any(dim=1, keepdim=True)
        mask = active | ~any_active  # a step with no active track attends to all rather than to nothing
        virtual = self.gather(virtual, points, key_mask=mask)
        virtual = self.mix(virtual)
        return self.scatter(points, virtual)


class UpdateTransformer(nn.Module):
    """tokens [B, N, S, D] -> [B, N, S, D], alternating time attention and point attention."""

    def __init__(self, dim: int, heads: int, mlp_ratio: float, blocks: int, num_virtual: int) -> None:
        super().__init__()
        self.time_layers = nn.ModuleList(AttentionBlock(dim, heads, mlp_ratio) for _ in range(blocks))
        self.point_layers = nn.ModuleList(PointAttention(dim, heads, mlp_ratio, num_virtual)
                                          for _ in range(blocks))

    def forward(self, tokens: torch.Tensor, active: torch.Tensor) -> torch.Tensor:
        """active [B, N]: tracks taking part in this window."""
        b, n, s, d = tokens.shape
        step_active = active[:, None, :].expand(b, s, n).reshape(b * s, n)
        for time_layer, point_layer in zip(self.time_layers, self.point_layers):
            tokens = time_layer(tokens.reshape(b * n, s, d)).reshape(b, n, s, d)
            per_step = tokens.transpose(1, 2).reshape(b * s, n, d)
            tokens = point_layer(per_step, step_active).reshape(b, s, n, d).transpose(1, 2)
        return tokens
