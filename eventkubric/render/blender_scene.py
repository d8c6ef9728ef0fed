"""Build the Blender scene of one sample from a `SceneSpec` and its `Trajectories` (stage 3 set-up).

Poses are keyframed for every recorded frame -1..T so Cycles' Vector pass sees real motion on both sides
of each rendered frame. Blender frame numbers are offset so that trajectory row r (frame r - 1) is
Blender frame r + 1: Blender never has to evaluate a negative frame.
"""

from __future__ import annotations

import math
from pathlib import Path

import bpy
import mathutils
import numpy as np
import trimesh
from bpy_extras import anim_utils

from eventkubric.config.settings import ENVIRONMENTS
from eventkubric.errors import AssetError, InputError
from eventkubric.render.hdri_sun import find_suns, without_suns
from eventkubric.render.materials import (OBJECT_COORDS_AOV, build_backdrop_emission, build_material,
                                          build_projected_floor)
from eventkubric.render.surfaces import add_corner_data, build_surface_material, read_surface
from eventkubric.scene.spec import EnvironmentSpec, ObjectSpec, SceneSpec, Trajectories

BLENDER_FRAME_OF_ROW = 1  # Blender frame = trajectory row + 1 = render frame + 2
OPENCV_TO_BLENDER_CAMERA = np.diag([1.0, -1.0, -1.0, 1.0])  # Blender cameras look down -z with y up
SHARP_EDGE_ANGLE = math.radians(30.0)
_LINEAR = 1  # enum value of 'LINEAR' in FCurve keyframe interpolation
# Cycles' physical sky is ~5x brighter than a strength-3 sun: scale it so sky_strength 1 gives sun and
# sky light of similar weight (mean scene radiance ~0.5, well exposed in sRGB).
SKY_SCALE = 0.1
# Importance map of the procedural world light: AUTOMATIC picks 1024^2, whose baking costs ~5 s per scene
# on 2 CPU cores; the sky is smooth (the sun is a lamp), so 256^2 gives the same image within noise. An
# HDRI holds its sun in the image: its map has the image's own width (hdri_map_resolution), see there.
WORLD_MAP_RESOLUTION = 256


def blender_frame(render_frame: int) -> int:
    """Blender frame number of render frame k (row k + 1 of the trajectories)."""
    return render_frame + 1 + BLENDER_FRAME_OF_ROW


def reset() -> bpy.types.Scene:
    """Empty factory state, so nothing from a previous sample leaks into this one."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


def load_mesh(path: str, name: str, surface: tuple[dict, np.ndarray, str] | None = None) -> bpy.types.Mesh:
    """Read a mesh file with trimesh into a Blender mesh, smooth-shaded with sharp edges kept sharp.

    `surface` (description, per-corner array, its path) adds the asset's UVs or colours per face corner.
    """
    if not Path(path).is_file():
        raise AssetError(f"mesh file '{path}' does not exist; regenerate the asset cache or fix the path")
    try:
        loaded = trimesh.load(path, force="mesh", process=False)
        # rebuild from positions only: vertices split at UV/normal seams are merged, so smooth shading
        # has no seams (UVs, where an asset has them, are per face corner and need no split vertices)
        mesh = trimesh.Trimesh(vertices=loaded.vertices, faces=loaded.faces, process=True)
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        faces = np.asarray(mesh.faces, dtype=np.int64)
    except Exception as exc:  # trimesh raises many unrelated types for unreadable files
        raise AssetError(f"mesh file '{path}' cannot be read ({type(exc).__name__}); replace the file") from None
    if len(faces) == 0 or not np.isfinite(vertices).all():
        raise AssetError(f"mesh file '{path}' has no faces or non-finite vertices; replace the file")
    data = bpy.data.meshes.new(name)
    data.from_pydata(vertices.tolist(), [], faces.tolist())
    if surface is not None:
        add_corner_data(data, *surface)
    data.validate()
    data.polygons.foreach_set("use_smooth", np.ones(len(data.polygons), dtype=bool))
    data.set_sharp_from_angle(angle=SHARP_EDGE_ANGLE)
    data.update()
    return data


def _keyframe(owner: bpy.types.Object, channels: dict[str, np.ndarray]) -> None:
    """Linear keyframes at Blender frames BLENDER_FRAME_OF_ROW + r for each row r of every channel."""
    animation = owner.animation_data_create()
    action = bpy.data.actions.new(f"{owner.name}_motion")
    slot = action.slots.new(id_type="OBJECT", name=owner.name)
    animation.action = action
    animation.action_slot = slot
    bag = anim_utils.action_ensure_channelbag_for_slot(action, slot)
    for path, values in channels.items():
        frames = BLENDER_FRAME_OF_ROW + np.arange(len(values), dtype=np.float64)
        for axis in range(values.shape[1]):
            curve = bag.fcurves.new(path, index=axis)
            curve.keyframe_points.add(len(values))
            points = np.stack([frames, values[:, axis]], axis=1).astype(np.float32)
            curve.keyframe_points.foreach_set("co", points.ravel())
            curve.keyframe_points.foreach_set("interpolation", np.full(len(values), _LINEAR, np.int32))
            curve.update()


def _pose_channels(poses: np.ndarray) -> dict[str, np.ndarray]:
    """Location and (sign-continuous) quaternion per frame from rigid 4x4 world-from-local matrices."""
    quats = np.array([mathutils.Matrix(p[:3, :3].tolist()).to_quaternion()[:] for p in poses])
    for r in range(1, len(quats)):
        if np.dot(quats[r], quats[r - 1]) < 0:
            quats[r] = -quats[r]
    return {"location": poses[:, :3, 3].copy(), "rotation_quaternion": quats}


def add_object(spec: ObjectSpec, poses: np.ndarray, collection: bpy.types.Collection) -> bpy.types.Object:
    """One rigid object: mesh, material (with object-coordinate AOV), segmentation id, keyframed pose.

    The material is the asset's own surface when the spec names one, else the procedural `spec.material`.
    """
    name = f"object_{spec.index:03d}"
    if spec.surface_path:
        meta, corners = read_surface(spec.surface_path)
        obj = bpy.data.objects.new(name, load_mesh(spec.mesh_path, name, (meta, corners, spec.surface_path)))
        obj.data.materials.append(build_surface_material(spec.surface_path, meta, name))
    else:
        obj = bpy.data.objects.new(name, load_mesh(spec.mesh_path, name))
        obj.data.materials.append(build_material(spec.material, name, object_coordinates=True))
    obj.pass_index = spec.index
    obj.rotation_mode = "QUATERNION"
    obj.scale = (spec.scale,) * 3
    collection.objects.link(obj)
    _keyframe(obj, _pose_channels(poses))
    return obj


def add_camera(scene: bpy.types.Scene, spec: SceneSpec, traj: Trajectories) -> bpy.types.Object:
    """Camera whose projection equals `traj.intrinsics` (pixel centres at integer coordinates)."""
    K = np.asarray(traj.intrinsics, dtype=np.float64)
    width, height = spec.camera.width, spec.camera.height
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    if not (fx > 0 and abs(fx - fy) <= 1e-6 * fx and abs(K[0, 1]) < 1e-9):
        raise InputError(f"camera intrinsics need square pixels and no skew (fx={fx}, fy={fy}); fix the camera")
    data = bpy.data.cameras.new("camera")
    data.sensor_fit = "HORIZONTAL"
    data.sensor_width = spec.camera.sensor_width_mm
    data.lens = fx * spec.camera.sensor_width_mm / width
    data.shift_x = ((width - 1) / 2.0 - cx) / width
    data.shift_y = (cy - (height - 1) / 2.0) / width
    data.clip_start = 0.01
    data.clip_end = 10.0 * max(spec.environment.dome_radius, 100.0)
    camera = bpy.data.objects.new("camera", data)
    camera.rotation_mode = "QUATERNION"
    scene.collection.objects.link(camera)
    scene.camera = camera
    _keyframe(camera, _pose_channels(np.asarray(traj.camera_poses) @ OPENCV_TO_BLENDER_CAMERA))
    return camera


def _hemisphere(radius: float, segments: int = 96, rings: int = 24) -> tuple[np.ndarray, list[tuple]]:
    """Vertices and inward-facing quads of a half sphere standing on z = 0 (the backdrop dome)."""
    polar = np.linspace(0.0, math.pi / 2, rings + 1)  # 0 at the top
    azimuth = np.linspace(0.0, 2 * math.pi, segments, endpoint=False)
    p, a = np.meshgrid(polar[1:], azimuth, indexing="ij")
    ring_vertices = np.stack([np.sin(p) * np.cos(a), np.sin(p) * np.sin(a), np.cos(p)], -1).reshape(-1, 3)
    vertices = np.vstack([[0.0, 0.0, 1.0], ring_vertices]) * radius
    faces = [(0, 1 + (s + 1) % segments, 1 + s) for s in range(segments)]
    for r in range(rings - 1):
        for s in range(segments):
            a0, a1 = 1 + r * segments + s, 1 + r * segments + (s + 1) % segments
            faces.append((a0, a1, a1 + segments, a0 + segments))
    return vertices, faces


def _backdrop_object(name: str, vertices, faces, material, collection) -> bpy.types.Object:
    data = bpy.data.meshes.new(name)
    data.from_pydata(np.asarray(vertices).tolist(), [], faces)
    data.polygons.foreach_set("use_smooth", np.ones(len(data.polygons), dtype=bool))
    data.update()
    data.materials.append(material)
    obj = bpy.data.objects.new(name, data)
    obj.pass_index = 0
    collection.objects.link(obj)
    return obj


def hdri_map_resolution(image: bpy.types.Image) -> int:
    """The world importance map of an HDRI at the image's own width, one map texel per image texel.

    A coarser map spreads the sun's few bright texels over a larger cell: most light samples aimed at the
    sun then miss it and the rare ones that hit are very bright. That heavy-tailed noise is what adaptive
    sampling stops early on and the denoiser flattens: with a 256-wide map the preset rendered seed 4's
    floor 13 % darker than a 256-sample render, which was itself 5 % darker than one with this map
    (docs/render.md, "The floor's brightness bias").
    """
    return max(WORLD_MAP_RESOLUTION, int(image.size[0]))


def _world_background(scene: bpy.types.Scene, strength: float, map_resolution: int = WORLD_MAP_RESOLUTION) -> tuple:
    world = bpy.data.worlds.new("world")
    world.cycles.sampling_method = "MANUAL"
    world.cycles.sample_map_resolution = map_resolution
    scene.world = world
    nodes, links = world.node_tree.nodes, world.node_tree.links
    background = next(n for n in nodes if n.bl_idname == "ShaderNodeBackground")
    background.inputs["Strength"].default_value = strength
    return nodes, links, background


def _load_hdri(path: str | None) -> bpy.types.Image:
    if not path or not Path(path).is_file():
        raise AssetError(f"HDRI file '{path}' does not exist; fix scene.hdri_dirs or use environment 'procedural'")
    try:
        image = bpy.data.images.load(path, check_existing=True)
        ok = image.size[0] > 0 and image.size[1] > 0
    except RuntimeError:
        ok = False
    if not ok:
        raise AssetError(f"HDRI file '{path}' cannot be read as an image; replace it with a valid .hdr/.exr")
    return image


def add_environment(scene: bpy.types.Scene, env: EnvironmentSpec, collection, sun_lamp: bool = False) -> None:
    """Floor and dome (hidden from shadow and diffuse rays so sky light reaches the scene) and the lighting.

    Procedural: a sky texture plus a sun lamp. HDRI: the image lights the world and is shown on the dome
    (so every camera ray hits geometry and depth/flow are defined for the backdrop too) and, projected from
    `floor_projection_height`, on the diffuse floor. Each light path meets the sky once: the HDRI dome is
    seen by camera rays only, every other ray passes it to the world. With `sun_lamp`, an HDRI's compact
    suns light the scene as lamps (world_light_image).
    """
    if env.kind not in ENVIRONMENTS:
        raise InputError(f"environment kind '{env.kind}' is unknown; use one of {', '.join(ENVIRONMENTS)}")
    radius = env.dome_radius
    image = _load_hdri(env.hdri_path) if env.kind == "hdri" else None
    if image is not None:
        floor_material = build_projected_floor(image, env.hdri_rotation, env.floor_projection_height,
                                               env.floor_material, "floor")
    else:
        floor_material = build_material(env.floor_material, "floor", object_coordinates=False)
    angles = np.linspace(0.0, 2 * math.pi, 96, endpoint=False)
    rim = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], -1) * radius
    _backdrop_object("floor", np.vstack([[0.0, 0.0, 0.0], rim]),
                     [(0, 1 + s, 1 + (s + 1) % 96) for s in range(96)], floor_material, collection)
    if image is not None:
        nodes, links, background = _world_background(scene, env.sky_strength, hdri_map_resolution(image))
        texture = nodes.new("ShaderNodeTexEnvironment")
        texture.image = world_light_image(scene, image, env) if sun_lamp else image
        coords = nodes.new("ShaderNodeTexCoord")
        mapping = nodes.new("ShaderNodeMapping")
        mapping.vector_type = "VECTOR"
        mapping.inputs["Rotation"].default_value = (0.0, 0.0, env.hdri_rotation)
        links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
        links.new(mapping.outputs["Vector"], texture.inputs["Vector"])
        links.new(texture.outputs["Color"], background.inputs["Color"])
        dome_material = build_backdrop_emission(image, env.hdri_rotation, env.sky_strength, "dome")
        # The dome only backs camera rays: every other ray sees the world alone, so each path meets the sky
        # once, and the dome's emissive faces are no lights. As a light beside the world the dome drew
        # light samples that diffuse surfaces ignore (docs/render.md)
        dome_material.cycles.emission_sampling = "NONE"
    else:
        nodes, links, background = _world_background(scene, env.sky_strength * SKY_SCALE)
        sky = nodes.new("ShaderNodeTexSky")
        sky.sky_type = "SINGLE_SCATTERING"
        sky.sun_disc = False
        sky.sun_elevation = env.sun_elevation
        sky.sun_rotation = env.sun_azimuth
        links.new(sky.outputs["Color"], background.inputs["Color"])
        dome_material = build_material(env.dome_material, "dome", object_coordinates=False)
        _add_sun(scene, env)
    vertices, faces = _hemisphere(radius)
    dome = _backdrop_object("dome", vertices, faces, dome_material, collection)
    for ray in ("visible_diffuse", "visible_shadow", "visible_transmission", "visible_volume_scatter"):
        setattr(dome, ray, False)
    dome.visible_glossy = image is None  # the HDRI dome: camera rays only (above)


def world_light_image(scene: bpy.types.Scene, image: bpy.types.Image, env: EnvironmentSpec) -> bpy.types.Image:
    """The image that lights the world: the HDRI itself, or, when it holds compact suns (hdri_sun.py),
    the HDRI without them plus a sun lamp for each. The dome and the floor keep showing the HDRI."""
    width, height = image.size
    texels = np.empty(width * height * 4, np.float32)
    image.pixels.foreach_get(texels)
    texels = texels.reshape(height, width, 4)
    suns = find_suns(texels)
    if not suns:
        return image
    light = bpy.data.images.new(f"{image.name} without suns", width, height, alpha=True, float_buffer=True)
    light.colorspace_settings.name = image.colorspace_settings.name
    light.pixels.foreach_set(without_suns(texels, suns).ravel())
    light.pack()
    # the world looks the texture up at Rz(rotation) d (the mapping node), so a sun lies at Rz(-rotation)
    turn = mathutils.Matrix.Rotation(-env.hdri_rotation, 3, "Z")
    for sun in suns:
        strength = max(sun.irradiance_rgb)
        add_sun_lamp(scene, turn @ mathutils.Vector(sun.direction), strength * env.sky_strength, sun.angle,
                     tuple(c / strength for c in sun.irradiance_rgb))
    return light


def add_sun_lamp(scene: bpy.types.Scene, towards: mathutils.Vector, strength: float, angle: float,
                 color: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> None:
    """A sun lamp shining from direction `towards` with irradiance `strength` (W/m^2) and angular diameter
    `angle` (radians)."""
    light = bpy.data.lights.new("sun", type="SUN")
    light.energy = strength
    light.angle = angle
    light.color = color
    sun = bpy.data.objects.new("sun", light)
    sun.rotation_mode = "QUATERNION"
    sun.rotation_quaternion = towards.to_track_quat("Z", "Y")  # a sun lamp shines along its local -z
    scene.collection.objects.link(sun)


def _add_sun(scene: bpy.types.Scene, env: EnvironmentSpec) -> None:
    e, a = env.sun_elevation, env.sun_azimuth
    towards_sun = mathutils.Vector((math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)))
    add_sun_lamp(scene, towards_sun, env.sun_strength, math.radians(2.0))


def build_scene(spec: SceneSpec, traj: Trajectories, sun_lamp: bool = False) -> bpy.types.Scene:
    """A fresh Blender scene holding camera, objects, floor, dome and lights of one sample (`sun_lamp`:
    add_environment)."""
    num_rows = spec.num_frames + 2
    if traj.camera_poses.shape != (num_rows, 4, 4):
        raise InputError(f"camera poses have shape {traj.camera_poses.shape}, expected ({num_rows}, 4, 4) "
                         "for frames -1..T; rerun the simulation")
    if traj.object_poses.shape != (len(spec.objects), num_rows, 4, 4):
        raise InputError(f"object poses have shape {traj.object_poses.shape}, expected "
                         f"({len(spec.objects)}, {num_rows}, 4, 4); rerun the simulation")
    ids = [o.index for o in spec.objects]
    if sorted(ids) != list(range(1, len(ids) + 1)):
        raise InputError(f"object indices {ids} are not 1..K; fix the scene spec")
    scene = reset()
    scene.frame_start = blender_frame(0)
    scene.frame_end = blender_frame(spec.num_frames - 1)
    scene.render.fps = max(1, int(round(spec.fps)))
    scene.render.fps_base = scene.render.fps / spec.fps
    add_camera(scene, spec, traj)
    for k, obj in enumerate(spec.objects):
        add_object(obj, np.asarray(traj.object_poses[k]), scene.collection)
    add_environment(scene, spec.environment, scene.collection, sun_lamp)
    aov = scene.view_layers[0].aovs.add()
    aov.name = OBJECT_COORDS_AOV
    aov.type = "COLOR"
    return scene
