"""Scene-stage fixtures: a private asset cache per test session and small user mesh folders."""

import os

import numpy as np
import pytest
import trimesh


@pytest.fixture(scope="session", autouse=True)
def asset_cache(tmp_path_factory):
    """Prepared assets go to a fresh folder, so the tests also exercise building them (not a warm cache)."""
    path = tmp_path_factory.mktemp("asset_cache")
    old = os.environ.get("EVENTKUBRIC_CACHE")
    os.environ["EVENTKUBRIC_CACHE"] = str(path)
    yield path
    if old is None:
        os.environ.pop("EVENTKUBRIC_CACHE", None)
    else:
        os.environ["EVENTKUBRIC_CACHE"] = old


@pytest.fixture(scope="session")
def box_folder(tmp_path_factory):
    """A user folder with one off-centre 2 x 1 x 0.5 box saved as OBJ, PLY and GLB."""
    folder = tmp_path_factory.mktemp("user_boxes")
    box = trimesh.creation.box(extents=(2.0, 1.0, 0.5))
    box.apply_translation((5.0, -3.0, 2.0))
    for ext in ("obj", "ply", "glb"):
        box.export(folder / f"box.{ext}")
    return folder


@pytest.fixture(scope="session")
def cube_folder(tmp_path_factory):
    """A user folder holding only a unit cube (mass = scale^3 x density exactly; rests flat)."""
    folder = tmp_path_factory.mktemp("user_cube")
    trimesh.creation.box(extents=(1.0, 1.0, 1.0)).export(folder / "cube.obj")
    return folder


def transformed_vertices(mesh_path: str, scale: float, pose: np.ndarray) -> np.ndarray:
    """World coordinates of a render mesh under an object pose (scale first, then the rigid pose)."""
    mesh = trimesh.load(mesh_path, force="mesh", process=False)
    return (scale * np.asarray(mesh.vertices)) @ pose[:3, :3].T + pose[:3, 3]


@pytest.fixture(scope="session")
def solids_folder(tmp_path_factory):
    """A cube and an off-centre cone (its centre of mass is not its bounding-box centre)."""
    folder = tmp_path_factory.mktemp("user_solids")
    trimesh.creation.box(extents=(1.0, 1.0, 1.0)).export(folder / "cube.obj")
    cone = trimesh.creation.cone(radius=0.5, height=1.2, sections=32)
    cone.apply_translation((1.0, 2.0, 3.0))
    cone.export(folder / "cone.ply")
    return folder
