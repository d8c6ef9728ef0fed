"""Whether a bundled mesh can be simulated and rendered: `eventkubric check-assets`.

The pybullet_data meshes ship with the pinned wheel, so they are checked once, here, and the unusable
ones are listed with their reason under `[pybullet.dropped]` in the asset catalog; sampling never offers
them (catalog.py). A check is the asset's full preparation (finite vertices, faces left after dropping
degenerate ones, a solid of positive volume, the collision shape built) and PyBullet loading that shape
into a body with a finite, non-empty bounding box.
"""

from __future__ import annotations

import argparse

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from eventkubric.errors import AssetError
from eventkubric.native_output import native_output_to
from eventkubric.scene.catalog import AssetRef, bundled_refs, dropped_meshes, pybullet_data_dir
from eventkubric.scene.collision import collision_vertices
from eventkubric.scene.prepare import prepare_asset


def collision_problem(collision_path: str) -> str | None:
    """Why PyBullet cannot use this collision OBJ as a body's shape (None: it can)."""
    try:
        vertices = collision_vertices(collision_path)
    except (OSError, ValueError) as exc:
        return f"its collision shape cannot be read ({exc})"
    if len(vertices) < 4 or not np.all(np.isfinite(vertices)):
        return "its collision shape has too few or non-finite vertices"
    if np.linalg.matrix_rank(vertices - vertices.mean(axis=0)) < 3:
        return "its collision shape is flat (no volume)"
    with native_output_to(None):  # PyBullet's banner and warnings
        client = BulletClient(connection_mode=pybullet.DIRECT)
        try:
            shape = client.createCollisionShape(pybullet.GEOM_MESH, fileName=collision_path)
            body = client.createMultiBody(baseMass=1.0, baseCollisionShapeIndex=shape)
            low, high = (np.asarray(corner) for corner in client.getAABB(body))
        except pybullet.error as exc:
            return f"PyBullet cannot load its collision shape ({exc})"
        finally:
            client.disconnect()
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(high > low)):
        return "its collision shape has an empty or non-finite bounding box"
    return None


def unusable_reason(ref: AssetRef) -> str | None:
    """Why `ref` cannot be simulated and rendered (None: it can); prepares it as sampling would."""
    try:
        asset = prepare_asset(ref)
    except AssetError as exc:
        return str(exc)
    if not (asset.volume > 0 and np.all(np.isfinite(asset.inertia_diagonal))):
        return f"asset '{ref.asset_id}' has no positive volume or a non-finite inertia"
    return collision_problem(asset.collision_path)


def check_bundled() -> dict[str, str]:
    """Every bundled pybullet_data mesh checked, the recorded drops included: {relative path: reason}."""
    root = f"{pybullet_data_dir()}/"
    reasons = {}
    for ref in bundled_refs():
        reason = unusable_reason(ref)
        if reason is not None:  # paths relative to pybullet_data, as the catalog names them
            reasons[str(ref.path).removeprefix(root)] = reason.replace(root, "")
    return reasons


def configure(parser: argparse.ArgumentParser) -> None:
    del parser  # no options: the bundled pool is fixed by the pinned pybullet wheel


def run(args: argparse.Namespace) -> int:
    """Print the `[pybullet.dropped]` table the catalog should hold; exit 1 if it holds another one."""
    found = check_bundled()
    print("[pybullet.dropped]")
    for path, reason in sorted(found.items()):
        print(f"{_toml_string(path)} = {_toml_string(reason)}")
    return 0 if set(found) == set(dropped_meshes()) else 1


def _toml_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'
