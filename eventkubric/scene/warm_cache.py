"""Prepare every asset of the configured sources ahead of a dataset run (`eventkubric prepare-assets`).

Workers build missing assets on first use anyway (safely, by atomic rename); warming the cache first just
avoids many workers decomposing the same mesh at once and front-loads the V-HACD cost (~1 s per asset).
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor

from tqdm import tqdm

from eventkubric.config.settings import add_config_arguments, settings_from_args
from eventkubric.scene.cache import cache_dir
from eventkubric.scene.catalog import AssetRef, asset_pool
from eventkubric.scene.prepare import prepare_asset


def _prepare(ref: AssetRef) -> str:
    return prepare_asset(ref).collision_method


def prepare_all(sources: list[str], user_dirs: list[str], workers: int = 1, progress: bool = False) -> dict:
    """Build every missing prepared asset (the catalog's dropped meshes aside: no scene draws them);
    returns how many used each collision method."""
    refs = [ref for refs in asset_pool(sources, user_dirs).values() for ref in refs if ref.dropped is None]
    counts: dict[str, int] = {}
    with ProcessPoolExecutor(max_workers=max(1, workers)) as pool:
        results = pool.map(_prepare, refs, chunksize=8)
        for method in tqdm(results, total=len(refs), disable=not progress, desc="assets"):
            counts[method] = counts.get(method, 0) + 1
    return counts


def configure(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser)
    parser.add_argument("--workers", type=int, default=1, help="processes building assets in parallel")


def run(args: argparse.Namespace) -> int:
    cfg, _ = settings_from_args(args)
    counts = prepare_all(cfg.scene.asset_sources, cfg.scene.user_asset_dirs, args.workers, progress=True)
    print(f"{sum(counts.values())} assets ready in {cache_dir()}: "
          + ", ".join(f"{n} {method}" for method, n in sorted(counts.items())))
    return 0
