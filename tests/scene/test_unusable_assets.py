"""A mesh that ships unusable with pybullet_data is drawn again; the user's own broken meshes still fail."""

import numpy as np
import pytest

from eventkubric.errors import AssetError, UnusableMeshError
from eventkubric.scene.catalog import AssetRef, pybullet_data_dir
from eventkubric.scene.prepare import prepare_asset
from eventkubric.scene.sampling import _draw_usable_asset, _pick_asset

BROKEN = "random_urdfs/168/168.obj"  # all of its vertices are NaN in pybullet_data


@pytest.fixture
def broken_ref():
    return AssetRef("pybullet/random_urdfs/168", "pybullet", path=str(pybullet_data_dir() / BROKEN))


def test_the_shipped_mesh_is_unusable(broken_ref, asset_cache):
    with pytest.raises(UnusableMeshError, match="168"):
        prepare_asset(broken_ref)


def test_a_broken_pybullet_mesh_is_drawn_again_from_the_same_generator(broken_ref, asset_cache):
    good = AssetRef("pybullet/duck", "pybullet", path=str(pybullet_data_dir() / "duck.obj"))
    pool = {"pybullet": (broken_ref, good)}
    seed = next(s for s in range(100) if _pick_asset(np.random.default_rng(s), pool) is broken_ref)
    asset = _draw_usable_asset(np.random.default_rng(seed), pool)  # the broken mesh first, then another
    assert asset.asset_id == "pybullet/duck"


def test_a_pool_of_only_broken_pybullet_meshes_is_an_error(broken_ref, asset_cache):
    with pytest.raises(AssetError, match="draws in a row"):
        _draw_usable_asset(np.random.default_rng(0), {"pybullet": (broken_ref,)})


def test_a_broken_user_mesh_still_fails(tmp_path, asset_cache):
    path = tmp_path / "flat.obj"
    path.write_text("v nan nan nan\nv nan nan nan\nv nan nan nan\nf 1 2 3\n")
    with pytest.raises(UnusableMeshError):
        user_mesh = AssetRef("user/x/flat.obj", "user", path=str(path))
        _draw_usable_asset(np.random.default_rng(0), {"user": (user_mesh,)})
