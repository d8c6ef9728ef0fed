"""The asset catalog (`catalog.toml` beside this module, package data) and the assets each source offers."""

from __future__ import annotations

import functools
import tomllib
from dataclasses import dataclass
from importlib.resources import files
from importlib.resources.abc import Traversable
from pathlib import Path

from eventkubric.errors import AssetError

CATALOG: Traversable = files("eventkubric.scene") / "catalog.toml"


@dataclass(frozen=True)
class AssetRef:
    """Where one asset comes from: a primitive generator (with its parameters) or a mesh file."""

    asset_id: str
    source: str  # "primitives" | "pybullet" | "user"
    path: str | None = None  # mesh file, for file-based sources
    generator: str | None = None  # primitive name, for procedural assets
    dropped: str | None = None  # why a bundled mesh is never offered (catalog [pybullet.dropped])


@functools.lru_cache(maxsize=None)
def load_catalog() -> dict:
    try:
        with CATALOG.open("rb") as handle:
            return tomllib.load(handle)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise AssetError(f"asset catalog '{CATALOG}' cannot be read ({exc}); reinstall eventkubric") from None


def pybullet_data_dir() -> Path:
    import pybullet_data

    return Path(pybullet_data.getDataPath())


def _primitive_refs(catalog: dict) -> tuple[AssetRef, ...]:
    return tuple(AssetRef(f"primitive/{name}", "primitives", generator=name) for name in catalog["primitives"])


def dropped_meshes() -> dict[str, str]:
    """The bundled meshes that cannot be simulated or rendered, {path in pybullet_data: reason}, as
    `eventkubric check-assets` found them."""
    return dict(load_catalog()["pybullet"].get("dropped", {}))


@functools.lru_cache(maxsize=None)
def _pybullet_refs(pattern: str, named: tuple[tuple[str, str], ...],
                   dropped: tuple[tuple[str, str], ...]) -> tuple[AssetRef, ...]:
    root = pybullet_data_dir()
    reasons = dict(dropped)
    paths = [(f"pybullet/{name}", rel) for name, rel in named]
    paths += [(f"pybullet/random_urdfs/{path.stem}", path.relative_to(root).as_posix())
              for path in sorted(root.glob(pattern))]
    return tuple(AssetRef(asset_id, "pybullet", path=str(root / rel), dropped=reasons.get(rel))
                 for asset_id, rel in paths)


def bundled_refs() -> tuple[AssetRef, ...]:
    """Every mesh of the pybullet source, the dropped ones included (flagged with their reason)."""
    section = load_catalog()["pybullet"]
    return _pybullet_refs(section["random_urdfs"], tuple(section["named"].items()),
                          tuple(dropped_meshes().items()))


@functools.lru_cache(maxsize=None)
def _user_refs(folders: tuple[str, ...], extensions: tuple[str, ...]) -> tuple[AssetRef, ...]:
    refs = []
    for folder in folders:
        root = Path(folder).expanduser()
        if not root.is_dir():
            raise AssetError(f"user asset folder '{folder}' does not exist; fix scene.user_asset_dirs")
        files = sorted(p for p in root.rglob("*") if p.is_file() and p.suffix.lower().lstrip(".") in extensions)
        if not files:
            raise AssetError(f"user asset folder '{folder}' holds no {'/'.join(extensions)} meshes; "
                             "add meshes or drop it from scene.user_asset_dirs")
        refs += [AssetRef(f"user/{root.name}/{p.relative_to(root).as_posix()}", "user", path=str(p))
                 for p in files]
    return tuple(refs)


def asset_pool(sources: list[str], user_dirs: list[str]) -> dict[str, tuple[AssetRef, ...]]:
    """Assets per enabled source, in a fixed order (so sampling by index is reproducible). Dropped
    bundled meshes keep their place, flagged, so that dropping one moves no other asset's index."""
    catalog = load_catalog()
    pool: dict[str, tuple[AssetRef, ...]] = {}
    for source in sources:
        if source == "primitives":
            pool[source] = _primitive_refs(catalog)
        elif source == "pybullet":
            pool[source] = bundled_refs()
        elif source == "user":
            pool[source] = _user_refs(tuple(user_dirs), tuple(catalog["user"]["extensions"]))
        else:
            raise AssetError(f"unknown asset source '{source}'; use primitives, pybullet or user")
    return pool


def find_asset(asset_id: str, sources: list[str], user_dirs: list[str]) -> AssetRef:
    """The catalog entry of one asset id (e.g. to prepare it outside scene sampling)."""
    for refs in asset_pool(sources, user_dirs).values():
        for ref in refs:
            if ref.asset_id == asset_id:
                return ref
    raise AssetError(f"asset '{asset_id}' is not in the enabled sources {sources}; "
                     "check the id or scene.asset_sources")
