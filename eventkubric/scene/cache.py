"""Where prepared assets (normalised meshes, convex decompositions) are cached between runs and workers."""

from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    """`$EVENTKUBRIC_CACHE` if set, else `~/.cache/eventkubric`; created on first use."""
    root = os.environ.get("EVENTKUBRIC_CACHE")
    path = Path(root) if root else Path.home() / ".cache" / "eventkubric"
    path.mkdir(parents=True, exist_ok=True)
    return path
