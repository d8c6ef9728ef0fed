"""Stage 1: sample one scene (objects, materials, camera, environment) from (config, seed, index).

Pure apart from the asset cache: the same inputs give the same SceneSpec, bit for bit.
"""

from __future__ import annotations

import logging

import numpy as np

from eventkubric.config.settings import Config, SceneConfig
from eventkubric.errors import AssetError
from eventkubric.scene.camera import clip_duration_s, sample_camera
from eventkubric.scene.catalog import AssetRef, asset_pool
from eventkubric.scene.materials import sample_environment, sample_material
from eventkubric.scene.placement import position_range, random_quaternion, sample_position
from eventkubric.scene.prepare import PreparedAsset, prepare_asset
from eventkubric.scene.spec import ObjectSpec, SceneSpec

log = logging.getLogger(__name__)
MAX_DRAWS = 16  # draws of one object before a source that keeps giving unusable meshes is an error


def _pick_asset(rng: np.random.Generator, pool: dict[str, tuple[AssetRef, ...]]) -> AssetRef:
    """A source uniformly, then an asset of it uniformly (so ~1000 pybullet blobs do not swamp primitives)."""
    sources = sorted(pool)
    refs = pool[sources[int(rng.integers(len(sources)))]]
    return refs[int(rng.integers(len(refs)))]


def _draw_usable_asset(rng: np.random.Generator, pool: dict[str, tuple[AssetRef, ...]]) -> PreparedAsset:
    """The prepared asset of one draw; a bundled mesh the catalog drops is drawn again.

    pybullet_data's random_urdfs/168/168.obj holds only NaN vertices (paper scene index 105 drew it and
    failed): `eventkubric check-assets` lists every such mesh. Drawing again from the same generator keeps
    every other scene as it was, bit for bit. A user's own mesh is prepared whatever it holds, so a broken
    one fails with its error, since only the user can fix it.
    """
    for _ in range(MAX_DRAWS):
        ref = _pick_asset(rng, pool)
        if ref.dropped is None:
            return prepare_asset(ref)
        log.debug("not offering %s: %s", ref.asset_id, ref.dropped)
    raise AssetError(f"{MAX_DRAWS} draws in a row gave meshes the asset catalog drops; "
                     "enable another source in scene.asset_sources")


def spawn_box(scene: SceneConfig, is_dynamic: bool) -> tuple[tuple, tuple]:
    if is_dynamic:
        return scene.dynamic_spawn_min, scene.dynamic_spawn_max
    return scene.static_spawn_min, scene.static_spawn_max


def inward_velocity(rng: np.random.Generator, scene: SceneConfig, position) -> np.ndarray:
    """U(vmin, vmax) - (x, y, 0): biased towards the centre (Kubric MOVi)."""
    return rng.uniform(scene.dynamic_velocity_min, scene.dynamic_velocity_max) - np.array([*position[:2], 0.0])


def _sample_object(rng: np.random.Generator, cfg: Config, pool, index: int, is_dynamic: bool) -> ObjectSpec:
    scene = cfg.scene
    asset = _draw_usable_asset(rng, pool)
    scale = float(rng.uniform(*scene.object_scale))
    rotation = random_quaternion(rng)
    material = sample_material(rng)
    low, high = position_range(asset.hull_vertices, rotation, *spawn_box(scene, is_dynamic), scale)
    position = sample_position(rng, low, high)
    velocity = (0.0, 0.0, 0.0)
    if is_dynamic:
        velocity = tuple(float(v) for v in inward_velocity(rng, scene, position))
    mass = float(asset.volume * scale ** 3 * material.density)
    inertia = tuple(float(mass * scale ** 2 * v) for v in asset.inertia_diagonal)
    return ObjectSpec(index=index, asset_id=asset.asset_id, mesh_path=asset.mesh_path,
                      collision_path=asset.collision_path, scale=scale, mass=mass, is_dynamic=is_dynamic,
                      material=material, position=position, rotation=rotation, velocity=velocity,
                      inertia_diagonal=inertia, surface_path=asset.surface_path if scene.asset_textures else None)


def sample_scene(cfg: Config, seed: int, index: int, rng: np.random.Generator) -> SceneSpec:
    """Static objects first (ids 1..S), then dynamic ones (S+1..K); camera and environment last.

    `rng`: the scene generator the chain hands out for (seed, index); `seed` and `index` are recorded."""
    scene = cfg.scene
    pool = asset_pool(scene.asset_sources, scene.user_asset_dirs)
    num_static = int(rng.integers(scene.static_objects[0], scene.static_objects[1] + 1))
    num_dynamic = int(rng.integers(scene.dynamic_objects[0], scene.dynamic_objects[1] + 1))
    objects = [_sample_object(rng, cfg, pool, k + 1, is_dynamic=k >= num_static)
               for k in range(num_static + num_dynamic)]
    camera = sample_camera(rng, scene.camera, cfg.render.width, cfg.render.height,
                           clip_duration_s(cfg.render.num_frames, cfg.render.fps))
    environment = sample_environment(rng, scene)
    return SceneSpec(seed=seed, index=index, num_frames=cfg.render.num_frames, fps=cfg.render.fps,
                     objects=objects, camera=camera, environment=environment)
