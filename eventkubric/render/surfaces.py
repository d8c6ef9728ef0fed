"""Blender materials for an asset's own surface (`eventkubric.scene.surface`): image textures or colours.

The per-corner UVs or colours become a face-corner attribute of the Blender mesh, so the mesh keeps the
merged vertices (and smooth shading) it has without a texture: only the material differs, never the
geometry, and depth, flow, segmentation and object coordinates are the same with or without textures.
Normal maps (where an asset has one) shade the beauty render only: the data render turns them off, so
`frames/normals` holds the geometric normals and the tracks do not depend on textures.
"""

from __future__ import annotations

import json
from pathlib import Path

import bpy
import numpy as np

from eventkubric.errors import AssetError
from eventkubric.render.materials import add_object_coordinates

UV_LAYER = "UVMap"
COLOR_LAYER = "Col"


def read_surface(surface_path: str) -> tuple[dict, np.ndarray]:
    """The surface description and its per-corner array; a missing or broken cache entry names the file."""
    folder = Path(surface_path).parent
    try:
        meta = json.loads(Path(surface_path).read_text())
        corners = np.load(folder / meta["corners"])
    except (OSError, ValueError, KeyError) as exc:
        raise AssetError(f"asset surface '{surface_path}' cannot be read ({type(exc).__name__}); "
                         "delete the asset cache folder to rebuild it") from None
    return meta, corners


def add_corner_data(data: bpy.types.Mesh, meta: dict, corners: np.ndarray, path: str) -> None:
    """UVs or colours per face corner; call before `Mesh.validate` so Blender keeps them in step."""
    if len(corners) != len(data.polygons):
        raise AssetError(f"asset surface '{path}' has {len(corners)} faces, its mesh {len(data.polygons)}; "
                         "delete the asset cache folder to rebuild it")
    if meta["kind"] == "texture":
        layer = data.uv_layers.new(name=UV_LAYER)
        layer.data.foreach_set("uv", corners.astype(np.float32).ravel())
    else:
        layer = data.color_attributes.new(COLOR_LAYER, "FLOAT_COLOR", "CORNER")
        layer.data.foreach_set("color", corners.astype(np.float32).ravel())


def _image(folder: Path, meta: dict, name: str, non_color: bool) -> bpy.types.Image | None:
    if name not in meta["images"]:
        return None
    path = folder / meta["images"][name]
    try:
        image = bpy.data.images.load(str(path), check_existing=True)
    except RuntimeError:
        raise AssetError(f"texture '{path}' cannot be read; delete the asset cache folder to rebuild it") from None
    if non_color:
        image.colorspace_settings.name = "Non-Color"
    return image


def _texture_node(nodes, links, image: bpy.types.Image):
    uv = nodes.new("ShaderNodeUVMap")
    uv.uv_map = UV_LAYER
    texture = nodes.new("ShaderNodeTexImage")
    texture.image = image
    links.new(uv.outputs["UV"], texture.inputs["Vector"])
    return texture


def _scaled(nodes, links, socket, factor: float):
    multiply = nodes.new("ShaderNodeMath")
    multiply.operation = "MULTIPLY"
    multiply.inputs[1].default_value = factor
    links.new(socket, multiply.inputs[0])
    return multiply.outputs["Value"]


def _base_color(nodes, links, folder: Path, meta: dict):
    if meta["kind"] == "vertex_color":
        attribute = nodes.new("ShaderNodeVertexColor")
        attribute.layer_name = COLOR_LAYER
        return attribute.outputs["Color"]
    colour = _texture_node(nodes, links, _image(folder, meta, "base_color", non_color=False)).outputs["Color"]
    factor = meta["base_color_factor"]
    if any(abs(v - 1.0) > 1e-6 for v in factor[:3]):
        mix = nodes.new("ShaderNodeMix")
        mix.data_type = "RGBA"
        mix.blend_type = "MULTIPLY"
        mix.inputs["Factor"].default_value = 1.0
        links.new(colour, next(s for s in mix.inputs if s.name == "A" and s.type == "RGBA"))
        next(s for s in mix.inputs if s.name == "B" and s.type == "RGBA").default_value = (*factor[:3], 1.0)
        colour = next(s for s in mix.outputs if s.type == "RGBA")
    return colour


def build_surface_material(surface_path: str, meta: dict, name: str) -> bpy.types.Material:
    """Principled BSDF fed by the asset's base colour, roughness and normal maps (as far as it has them)."""
    folder = Path(surface_path).parent
    material = bpy.data.materials.new(name)
    nodes, links = material.node_tree.nodes, material.node_tree.links
    bsdf = next(n for n in nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    links.new(_base_color(nodes, links, folder, meta), bsdf.inputs["Base Color"])
    bsdf.inputs["Roughness"].default_value = meta["roughness"]
    bsdf.inputs["Metallic"].default_value = meta["metallic"]
    roughness = _image(folder, meta, "roughness", non_color=True)
    if roughness is not None:
        channels = nodes.new("ShaderNodeSeparateColor")
        links.new(_texture_node(nodes, links, roughness).outputs["Color"], channels.inputs["Color"])
        channel = channels.outputs[meta["roughness_channel"]]
        links.new(_scaled(nodes, links, channel, meta["roughness"]) if meta["roughness_channel"] else channel,
                  bsdf.inputs["Roughness"])
        if meta["roughness_channel"]:  # glTF: metallic in blue, times the metallic factor
            links.new(_scaled(nodes, links, channels.outputs[2], meta["metallic"]), bsdf.inputs["Metallic"])
    normal = _image(folder, meta, "normal", non_color=True)
    if normal is not None:
        normal_map = nodes.new("ShaderNodeNormalMap")
        normal_map.uv_map = UV_LAYER
        links.new(_texture_node(nodes, links, normal).outputs["Color"], normal_map.inputs["Color"])
        links.new(normal_map.outputs["Normal"], bsdf.inputs["Normal"])
    add_object_coordinates(nodes, links)
    return material
