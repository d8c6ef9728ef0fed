"""Bundled meshes that cannot be simulated are never offered (the catalog's [pybullet.dropped], found by
`eventkubric check-assets`); the user's own broken meshes still fail, naming the file."""

import dataclasses

import numpy as np
import pytest

from eventkubric.errors import AssetError, UnusableMeshError
from eventkubric.scene.asset_check import check_bundled, collision_problem, unusable_reason
from eventkubric.scene.catalog import AssetRef, asset_pool, dropped_meshes, pybullet_data_dir
from eventkubric.scene.prepare import prepare_asset
from eventkubric.scene.sampling import _draw_usable_asset, _pick_asset

BROKEN = "random_urdfs/168/168.obj"  # all of its vertices are NaN in pybullet_data


@pytest.fixture
def broken_ref():
    return AssetRef("pybullet/random_urdfs/168", "pybullet", path=str(pybullet_data_dir() / BROKEN))


def test_the_shipped_mesh_is_unusable(broken_ref, asset_cache):
    with pytest.raises(UnusableMeshError, match="168"):
        prepare_asset(broken_ref)


def test_each_dropped_mesh_fails_the_check_with_its_recorded_reason(asset_cache):
    dropped = dropped_meshes()
    assert BROKEN in dropped
    root = f"{pybullet_data_dir()}/"
    for path, reason in dropped.items():
        ref = AssetRef(f"pybullet/{path}", "pybullet", path=root + path)
        assert unusable_reason(ref).replace(root, "") == reason


def test_the_pool_flags_the_dropped_mesh_in_its_place_and_a_draw_of_it_is_drawn_again(asset_cache):
    refs = asset_pool(["pybullet"], [])["pybullet"]
    assert [ref.asset_id for ref in refs if ref.dropped] == ["pybullet/random_urdfs/168"]
    pool = {"pybullet": refs}
    seed = next(s for s in range(10_000) if _pick_asset(np.random.default_rng(s), pool).dropped)
    rng = np.random.default_rng(seed)
    asset = _draw_usable_asset(rng, pool)  # the dropped mesh first, then the next draw of the same generator
    again = np.random.default_rng(seed)
    _pick_asset(again, pool)
    assert asset.asset_id == _pick_asset(again, pool).asset_id != "pybullet/random_urdfs/168"


def test_a_pool_of_only_dropped_meshes_is_an_error(broken_ref):
    dropped = dataclasses.replace(broken_ref, dropped="no triangles")
    with pytest.raises(AssetError, match="draws in a row"):
        _draw_usable_asset(np.random.default_rng(0), {"pybullet": (dropped,)})


def test_a_broken_user_mesh_still_fails(tmp_path, asset_cache):
    path = tmp_path / "flat.obj"
    path.write_text("v nan nan nan\nv nan nan nan\nv nan nan nan\nf 1 2 3\n")
    with pytest.raises(UnusableMeshError):
        user_mesh = AssetRef("user/x/flat.obj", "user", path=str(path))
        _draw_usable_asset(np.random.default_rng(0), {"user": (user_mesh,)})


@pytest.mark.parametrize("text, reason", [
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "too few or non-finite"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n", "flat"),
    ("v nan 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n", "non-finite"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n", None),
])
def test_a_collision_shape_is_usable_only_if_it_encloses_a_volume(tmp_path, text, reason):
    path = tmp_path / "collision.obj"
    path.write_text(text)
    found = collision_problem(str(path))
    assert found is None if reason is None else reason in found


@pytest.mark.slow
def test_checking_every_bundled_mesh_finds_exactly_the_dropped_ones(asset_cache):
    """About 1000 meshes prepared from cold (V-HACD: ~1 s each): `eventkubric check-assets` does the same."""
    assert set(check_bundled()) == set(dropped_meshes())
