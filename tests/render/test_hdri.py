"""`scene.environment = "hdri"` with no folders uses the HDRIs bundled with bpy: they light the objects,
back every camera ray on the dome and appear, projected, on the (shadow-receiving) floor."""

from __future__ import annotations

import dataclasses

import h5py
import numpy as np

from eventkubric.config import load_config
from eventkubric.render import render_sample
from eventkubric.scene import sample_scene, simulate
from eventkubric.scene.materials import bundled_hdri_dir


def _hdri_config():
    return load_config("smoke", overrides=['scene.environment="hdri"', "render.num_frames=2",
                                           "render.width=40", "render.height=40"])


def test_bundled_hdris_are_picked_and_rotated_per_sample():
    cfg = _hdri_config()
    envs = [sample_scene(cfg, 0, i).environment for i in range(8)]
    assert all(e.hdri_path.startswith(str(bundled_hdri_dir())) for e in envs)
    assert len({e.hdri_path for e in envs}) >= 3 and len({e.hdri_rotation for e in envs}) == 8
    assert sample_scene(cfg, 0, 3).environment == envs[3]
    assert (bundled_hdri_dir() / "license.txt").is_file()


def _render(tmp_path, spec, traj, cfg, name):
    with h5py.File(tmp_path / name, "w") as h5:
        render_sample(spec, traj, cfg, h5, threads=2)
        return {k: h5[f"frames/{k}"][0] for k in ("radiance", "depth", "segmentation", "normals")}


def test_bundled_hdri_lights_the_scene_and_shows_on_floor_and_dome(tmp_path):
    cfg = _hdri_config()
    spec = sample_scene(cfg, 0, 1)
    traj = simulate(spec, cfg)
    first = _render(tmp_path, spec, traj, cfg, "a.h5")
    turned = dataclasses.replace(spec, environment=dataclasses.replace(
        spec.environment, hdri_rotation=spec.environment.hdri_rotation + np.pi))
    second = _render(tmp_path, turned, traj, cfg, "b.h5")
    assert np.isfinite(first["depth"]).all()
    objects = first["segmentation"] > 0
    assert first["radiance"][objects].mean() > 0.02, "objects must be lit by the HDRI"
    floor = ~objects & (first["normals"][..., 2] > 0.99)
    assert floor.sum() > 20
    luminance = lambda r: r.astype(float) @ [0.2126, 0.7152, 0.0722]  # noqa: E731
    change = np.abs(luminance(first["radiance"]) - luminance(second["radiance"]))[floor]
    assert change.mean() > 0.05 * luminance(first["radiance"])[floor].mean(), "floor follows the HDRI"
