"""Small textured asset files written by the tests themselves: OBJ+MTL+PNG (colour and normal map) in the
Google Scanned Objects layout, a GLB with an embedded image, a PLY with vertex colours.

Every asset is a box whose six faces each carry the whole texture, a high-contrast pattern, so a render
with the texture differs clearly from one with a procedural material.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

EXTENTS = (1.0, 0.7, 0.5)
STRIPE_COLOURS = ((230, 30, 30), (30, 200, 40), (30, 60, 230), (240, 220, 30))  # sRGB, one per stripe


def stripes(size: int = 32) -> Image.Image:
    """Four vertical stripes of saturated colours (column x -> colour x * 4 // size)."""
    pixels = np.zeros((size, size, 3), dtype=np.uint8)
    for k, colour in enumerate(STRIPE_COLOURS):
        pixels[:, k * size // 4:(k + 1) * size // 4] = colour
    return Image.fromarray(pixels)


def bumps(size: int = 32) -> Image.Image:
    """A tangent-space normal map of diagonal ridges, strong enough to turn the shading normals."""
    phase = np.add.outer(np.arange(size), np.arange(size)) * (2 * np.pi / 8)
    tilt = 0.6 * np.sin(phase)
    normal = np.stack([tilt, tilt, np.sqrt(1 - 2 * tilt ** 2)], axis=-1)
    return Image.fromarray(np.round((normal + 1) * 127.5).astype(np.uint8))


def uv_box() -> trimesh.Trimesh:
    """A box with split vertices, each face's two triangles spanning the unit UV square."""
    box = trimesh.creation.box(extents=EXTENTS)
    box.unmerge_vertices()
    uv = np.zeros((len(box.vertices), 2))
    for pair in range(len(box.faces) // 2):  # trimesh's box lists each side as two consecutive triangles
        corners = box.faces[2 * pair:2 * pair + 2].ravel()
        positions = box.vertices[corners]
        normal = box.face_normals[2 * pair]
        u_axis, v_axis = [a for a in range(3) if abs(normal[a]) < 0.5]
        span = positions.max(axis=0) - positions.min(axis=0)
        uv[corners, 0] = (positions[:, u_axis] - positions[:, u_axis].min()) / span[u_axis]
        uv[corners, 1] = (positions[:, v_axis] - positions[:, v_axis].min()) / span[v_axis]
    box.visual = trimesh.visual.TextureVisuals(uv=uv)
    return box


def _obj_text(mesh: trimesh.Trimesh, mtl_name: str) -> str:
    lines = [f"mtllib {mtl_name}", "usemtl textured"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in mesh.vertices]
    lines += [f"vt {u:.6f} {v:.6f}" for u, v in mesh.visual.uv]
    lines += ["f " + " ".join(f"{i + 1}/{i + 1}" for i in face) for face in mesh.faces]
    return "\n".join(lines) + "\n"


def write_gso_object(root: Path, name: str = "striped_box", texture: bool = True) -> Path:
    """NAME/meshes/model.obj + model.mtl with `map_Kd ../materials/textures/texture.png`; returns the OBJ.

    `texture=False` leaves the image out (the .mtl still names it).
    """
    meshes = root / name / "meshes"
    textures = root / name / "materials" / "textures"
    meshes.mkdir(parents=True, exist_ok=True)
    textures.mkdir(parents=True, exist_ok=True)
    (meshes / "model.obj").write_text(_obj_text(uv_box(), "model.mtl"))
    (meshes / "model.mtl").write_text("newmtl textured\nKd 1 1 1\nmap_Kd ../materials/textures/texture.png\n"
                                      "norm ../materials/textures/normal.png\n")
    if texture:
        stripes().save(textures / "texture.png")
        bumps().save(textures / "normal.png")
    return meshes / "model.obj"


def write_glb(path: Path) -> Path:
    box = uv_box()
    box.visual = trimesh.visual.TextureVisuals(uv=box.visual.uv, image=stripes())
    path.parent.mkdir(parents=True, exist_ok=True)
    box.export(path)
    return path


def write_coloured_ply(path: Path) -> Path:
    """The box with one vertex colour per side (the stripe colours, then grey)."""
    box = trimesh.creation.box(extents=EXTENTS)
    box.unmerge_vertices()
    colours = np.zeros((len(box.vertices), 4), dtype=np.uint8)
    palette = list(STRIPE_COLOURS) + [(128, 128, 128), (20, 20, 20)]
    for pair in range(len(box.faces) // 2):
        colours[box.faces[2 * pair:2 * pair + 2].ravel()] = (*palette[pair], 255)
    box.visual = trimesh.visual.ColorVisuals(box, vertex_colors=colours)
    path.parent.mkdir(parents=True, exist_ok=True)
    box.export(path)
    return path
