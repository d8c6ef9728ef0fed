"""Turn a catalog entry into a ready-to-use asset: normalised render mesh, collision shape, mass data.

Normalised means centred on the centre of mass and scaled so the longest bounding-box side is 1; the
render mesh, the collision shape and the recorded poses all share these coordinates. Results are cached
under `cache_dir()/assets/<content hash>` and written atomically, so parallel workers can share them.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from eventkubric.errors import AssetError, UnusableMeshError
from eventkubric.scene.cache import cache_dir
from eventkubric.scene.catalog import AssetRef, load_catalog
from eventkubric.scene.collision import build_collision, hull_points
from eventkubric.scene.primitives import generate
from eventkubric.scene.surface import SURFACE_FILE, extract_surface, referenced_files, write_surface

PREPARE_VERSION = 2  # bump when normalisation, collision or surface building changes, to invalidate caches


@dataclass(frozen=True)
class PreparedAsset:
    """A normalised asset (longest side 1); multiply lengths by the object's scale."""

    asset_id: str
    mesh_path: str  # OBJ, z up, mesh coordinates as written (import without axis conversion)
    collision_path: str  # OBJ, one object per convex part
    volume: float  # m^3 at longest side 1 (convex-hull volume when the mesh is not watertight)
    watertight: bool
    inertia_diagonal: tuple[float, float, float]  # per kg, at longest side 1, mesh axes
    hull_vertices: np.ndarray  # [N, 3] convex-hull vertices, for bounding boxes under rotation
    collision_method: str
    surface_path: str | None = None  # the asset's own texture/colours (surface.json), None: procedural


def _load_mesh_file(path: str) -> trimesh.Trimesh:
    if not os.path.isfile(path):
        raise AssetError(f"asset file '{path}' does not exist; check the path or the asset folder")
    try:
        # textures may live in a sibling folder (Google Scanned Objects: ../materials/textures/)
        resolver = trimesh.resolvers.FilePathResolver(path, allow_anywhere=True)
        loaded = trimesh.load(path, force="mesh", process=True, resolver=resolver)
    except Exception as exc:  # trimesh raises many kinds for malformed files
        raise AssetError(f"asset file '{path}' is not a readable mesh ({type(exc).__name__}: {exc}); "
                         "replace or remove it") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise UnusableMeshError(f"asset file '{path}' holds no triangles; replace or remove it")
    return loaded


def _corner_order(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """Per face, which old corner each new corner is (repairs may flip a face's winding, never reorder)."""
    order = np.argmax(after[:, :, None] == before[:, None, :], axis=2)
    if not np.array_equal(np.take_along_axis(before, order, axis=1), after):
        raise AssetError("mesh repair reordered faces; per-corner texture data cannot follow")  # a bug
    return order


def _clean(mesh: trimesh.Trimesh, name: str,
           corners: np.ndarray | None = None) -> tuple[trimesh.Trimesh, np.ndarray | None]:
    """Merge duplicate vertices, drop degenerate faces, close small holes and orient faces outwards.

    `corners` ([F, 3, C] per-corner attributes of `mesh.faces`) follow every change of the faces; faces
    added to close holes get zeros.
    """
    if not np.all(np.isfinite(mesh.vertices)):
        raise UnusableMeshError(f"asset '{name}' has non-finite vertex coordinates; fix or remove the file")
    mesh = trimesh.Trimesh(vertices=mesh.vertices, faces=mesh.faces, process=True)  # no UV seams
    mesh.merge_vertices()
    keep = mesh.nondegenerate_faces()
    mesh.update_faces(keep)
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0 or np.min(mesh.extents) <= 0.0:
        raise UnusableMeshError(f"asset '{name}' is flat or empty after cleaning; a solid mesh is needed")
    if not mesh.is_watertight:
        trimesh.repair.fill_holes(mesh)
    before = mesh.faces.copy()
    trimesh.repair.fix_normals(mesh)
    if corners is None:
        return mesh, None
    corners = corners[keep]
    corners = np.concatenate([corners, np.zeros((len(before) - len(corners),) + corners.shape[1:], corners.dtype)])
    order = _corner_order(before, np.asarray(mesh.faces))
    return mesh, np.take_along_axis(corners, order[:, :, None], axis=1)


def _normalised(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, trimesh.Trimesh, bool]:
    """Centre on the centre of mass, scale the longest side to 1; also return the solid mass comes from."""
    watertight = bool(mesh.is_watertight and mesh.volume > 0)

    def solid() -> trimesh.Trimesh:  # the mesh itself, or its convex hull when it encloses no volume
        return mesh if watertight else mesh.convex_hull

    mesh.apply_translation(-solid().center_mass)
    mesh.apply_scale(1.0 / float(np.max(mesh.extents)))
    return mesh, solid(), watertight


def _source_key(ref: AssetRef, catalog: dict) -> str:
    digest = hashlib.sha256()
    settings = {"version": PREPARE_VERSION, "collision": catalog["collision"]}
    if ref.generator is not None:
        settings["primitive"] = [ref.generator, catalog["primitives"][ref.generator]]
    else:
        try:
            for path in [Path(ref.path), *referenced_files(ref.path)]:
                digest.update(path.read_bytes())
        except FileNotFoundError:
            raise AssetError(f"asset file '{ref.path}' does not exist; "
                             "check the path or the asset folder") from None
        except OSError as exc:
            raise AssetError(f"asset file '{ref.path}' cannot be read ({exc})") from None
    digest.update(json.dumps(settings, sort_keys=True).encode())
    return digest.hexdigest()[:32]


def _build(ref: AssetRef, catalog: dict, folder: Path) -> None:
    name = ref.path or ref.asset_id
    if ref.generator:
        raw = generate(ref.generator, catalog["primitives"][ref.generator])
    else:
        raw = _load_mesh_file(ref.path)
    surface = None if ref.generator else extract_surface(raw, ref.path)
    cleaned, corners = _clean(raw, name, None if surface is None else surface.corners)
    mesh, solid, watertight = _normalised(cleaned)
    inertia = np.diag(solid.moment_inertia) / solid.volume  # trimesh uses density 1: per unit mass
    folder.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=folder.parent))
    try:
        mesh.export(staging / "render.obj", file_type="obj", include_normals=False, include_color=False,
                    include_texture=False, header=None)
        collision = build_collision(mesh, staging / "render.obj", staging / "collision.obj", watertight,
                                    catalog["collision"])
        meta = {"asset_id": ref.asset_id, "source": name, "volume": float(solid.volume),
                "watertight": watertight, "inertia_diagonal": inertia.tolist(),
                "hull_vertices": hull_points(mesh).tolist(), "collision": collision}
        if surface is not None:
            surface.corners = corners
            write_surface(surface, staging)
        (staging / "meta.json").write_text(json.dumps(meta))
        try:
            os.rename(staging, folder)
        except OSError:  # another worker finished the same asset first
            if not (folder / "meta.json").is_file():
                raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)


@functools.lru_cache(maxsize=4096)
def _load_prepared(folder: Path, asset_id: str) -> PreparedAsset:
    meta = json.loads((folder / "meta.json").read_text())
    return PreparedAsset(asset_id=asset_id, mesh_path=str(folder / "render.obj"),
                         collision_path=str(folder / "collision.obj"), volume=meta["volume"],
                         watertight=meta["watertight"], inertia_diagonal=tuple(meta["inertia_diagonal"]),
                         hull_vertices=np.asarray(meta["hull_vertices"], dtype=np.float64),
                         collision_method=meta["collision"]["method"],
                         surface_path=str(folder / SURFACE_FILE) if (folder / SURFACE_FILE).is_file() else None)


def prepare_asset(ref: AssetRef | str | os.PathLike) -> PreparedAsset:
    """The cached prepared asset for a catalog entry or a mesh file path, built on first use (V-HACD: seconds)."""
    if not isinstance(ref, AssetRef):
        ref = AssetRef(f"file/{Path(ref).name}", "user", path=str(ref))
    catalog = load_catalog()
    folder = cache_dir() / "assets" / _source_key(ref, catalog)
    if not (folder / "meta.json").is_file():
        _build(ref, catalog, folder)
    return _load_prepared(folder, ref.asset_id)
