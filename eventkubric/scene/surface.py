"""An asset's own surface (image textures with UVs, or vertex colours), kept beside its prepared mesh.

Scanned and modelled assets carry photographic textures; trackers trained on events learn from texture
edges, so they are rendered with them instead of a procedural pattern. Attributes are stored per face
corner (`corners.npy`, [F, 3, C], same face order as `render.obj`): a UV seam then needs no split
vertices, so the render geometry and every annotation pass are the same with and without the texture.

Missing-file policy: an OBJ whose material library (.mtl) is absent has no texture (pybullet's lego
names one it does not ship) and keeps a procedural material; an image that a present .mtl, or a .gltf,
refers to but that is missing or unreadable is an `AssetError` naming it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from eventkubric.errors import AssetError

SURFACE_FILE = "surface.json"
CORNERS_FILE = "corners.npy"
DEFAULT_ROUGHNESS = 0.5  # Blender's Principled BSDF default, used when an asset states none
_MTL_MAPS = {"map_kd": "base_color", "map_pr": "roughness", "norm": "normal"}
_UNCOLOURED = (102, 102, 102, 255)  # trimesh's default colour for meshes without any


@dataclass
class Surface:
    """What the renderer needs: per-corner UVs (with images) or per-corner linear RGBA colours."""

    kind: str  # "texture" | "vertex_color"
    corners: np.ndarray  # [F, 3, 2] UVs or [F, 3, 4] linear RGBA, in the mesh's face order
    images: dict[str, Image.Image] = field(default_factory=dict)  # base_color, roughness, normal
    base_color_factor: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    roughness: float = DEFAULT_ROUGHNESS
    metallic: float = 0.0
    roughness_channel: int = 0  # 1 for glTF metallic-roughness images (roughness in green)


def _readable_image(path: Path, owner: Path) -> Path:
    if not path.is_file():
        raise AssetError(f"texture '{path}' named by '{owner}' does not exist; restore it or remove the reference")
    try:
        with Image.open(path) as image:
            image.verify()
    except Exception as exc:  # PIL raises many kinds for truncated or foreign files
        raise AssetError(f"texture '{path}' named by '{owner}' is not a readable image "
                         f"({type(exc).__name__}); replace it") from None
    return path


def _mtl_maps(mtl: Path) -> list[dict[str, Path]]:
    """Per material of an .mtl file, the image files of the maps we render (checked readable)."""
    materials: list[dict[str, Path]] = []
    for line in mtl.read_text(errors="replace").splitlines():
        words = line.split()
        if not words:
            continue
        key = words[0].lower()
        if key == "newmtl":
            materials.append({})
        elif key in _MTL_MAPS and len(words) > 1 and materials:
            materials[-1][_MTL_MAPS[key]] = _readable_image((mtl.parent / words[-1]).resolve(), mtl)
    return materials


def _obj_libraries(path: Path) -> list[Path]:
    names = [line.split(maxsplit=1)[1].strip() for line in path.read_text(errors="replace").splitlines()
             if line.startswith("mtllib ") and len(line.split()) > 1]
    return [(path.parent / name).resolve() for name in names if (path.parent / name).is_file()]


def _gltf_files(path: Path) -> list[Path]:
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise AssetError(f"glTF file '{path}' is not readable JSON ({type(exc).__name__}); replace it") from None
    files = []
    for kind in ("buffers", "images"):
        for entry in doc.get(kind, []):
            uri = entry.get("uri", "")
            if uri and not uri.startswith("data:"):
                target = (path.parent / uri).resolve()
                files.append(_readable_image(target, path) if kind == "images" else target)
    return files


def referenced_files(path: str | Path) -> list[Path]:
    """Files beside a mesh that shape its look (.mtl and images, glTF buffers), checked; for cache keys."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".obj":
        files = []
        for mtl in _obj_libraries(path):
            files.append(mtl)
            files += [image for maps in _mtl_maps(mtl) for image in maps.values()]
        return files
    if suffix == ".gltf":
        return _gltf_files(path)
    return []


def _extra_obj_maps(path: Path) -> dict[str, Image.Image]:
    """Roughness and normal maps of an OBJ whose library defines exactly one textured material."""
    textured = [maps for mtl in _obj_libraries(path) for maps in _mtl_maps(mtl) if maps]
    if len(textured) != 1:
        return {}
    return {name: Image.open(file) for name, file in textured[0].items() if name != "base_color"}


def _srgb_to_linear(srgb: np.ndarray) -> np.ndarray:
    return np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)


def _colour_surface(rgba: np.ndarray, faces: np.ndarray) -> Surface | None:
    """Vertex colours ([V, 4] uint8, sRGB) as linear per-corner colours; None when uncoloured."""
    if len(rgba) == 0 or np.all(rgba == _UNCOLOURED):
        return None
    linear = np.asarray(rgba, dtype=np.float64) / 255.0
    linear[:, :3] = _srgb_to_linear(linear[:, :3])
    return Surface("vertex_color", linear[faces].astype(np.float32))


def _texture_surface(mesh: trimesh.Trimesh, path: Path) -> Surface | None:
    material = mesh.visual.material
    from_gltf = isinstance(material, trimesh.visual.material.PBRMaterial)
    pbr = material if from_gltf else material.to_pbr()
    if pbr.baseColorTexture is None or mesh.visual.uv is None:
        return None
    images = {"base_color": pbr.baseColorTexture}
    surface = Surface("texture", np.asarray(mesh.visual.uv, dtype=np.float32)[mesh.faces], images)
    if from_gltf:
        factor = np.asarray(pbr.baseColorFactor if pbr.baseColorFactor is not None else (255,) * 4, float)
        surface.base_color_factor = tuple(float(v) for v in (factor / 255.0 if factor.max() > 1 else factor))
        surface.roughness = float(pbr.roughnessFactor if pbr.roughnessFactor is not None else 1.0)
        surface.metallic = float(pbr.metallicFactor if pbr.metallicFactor is not None else 1.0)
        if pbr.metallicRoughnessTexture is not None:
            images["roughness"], surface.roughness_channel = pbr.metallicRoughnessTexture, 1
        if pbr.normalTexture is not None:
            images["normal"] = pbr.normalTexture
    else:
        images.update(_extra_obj_maps(path))
    return surface


def extract_surface(mesh: trimesh.Trimesh, path: str | Path) -> Surface | None:
    """The surface a loaded mesh file carries, per corner of `mesh.faces`; None for a plain mesh."""
    visual = mesh.visual
    if visual.kind == "texture":
        return _texture_surface(mesh, Path(path))
    if visual.kind == "vertex":
        return _colour_surface(np.asarray(visual.vertex_colors), mesh.faces)
    if visual.kind == "face":
        faces = np.arange(len(mesh.faces))[:, None].repeat(3, axis=1)
        return _colour_surface(np.asarray(visual.face_colors), faces)
    return None


def write_surface(surface: Surface, folder: Path) -> None:
    """`surface.json`, `corners.npy` and one PNG per image into an asset folder being staged."""
    np.save(folder / CORNERS_FILE, surface.corners)
    images = {}
    for name, image in surface.images.items():
        mode = "RGB" if name != "base_color" or image.mode not in ("RGBA", "LA") else "RGBA"
        image.convert(mode).save(folder / f"{name}.png")
        images[name] = f"{name}.png"
    meta = {"kind": surface.kind, "corners": CORNERS_FILE, "images": images,
            "base_color_factor": list(surface.base_color_factor), "roughness": surface.roughness, "metallic": surface.metallic,
            "roughness_channel": surface.roughness_channel}
    (folder / SURFACE_FILE).write_text(json.dumps(meta))
