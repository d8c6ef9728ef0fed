"""Every pass of the contract is written with its shape and dtype, plus camera/, objects/ and attrs."""

from __future__ import annotations

import h5py
import hdf5plugin  # noqa: F401 - registers the Blosc filter for reading
import numpy as np

EXPECTED = {  # name -> (trailing shape after [T, H, W], dtype)
    "rgb": ((3,), np.uint8), "radiance": ((3,), np.float16), "depth": ((), np.float32),
    "segmentation": ((), np.uint16), "normals": ((3,), np.float16),
    "object_coordinates": ((3,), np.float16), "forward_flow": ((2,), np.float32),
    "backward_flow": ((2,), np.float32),
}


def test_every_pass_has_contract_shape_and_dtype(rendered, scene_inputs):
    path, _, _ = rendered
    spec, traj = scene_inputs
    T, H, W = spec.num_frames, spec.camera.height, spec.camera.width
    with h5py.File(path, "r") as f:
        for name, (tail, dtype) in EXPECTED.items():
            ds = f[f"frames/{name}"]
            assert ds.shape == (T, H, W, *tail), name
            assert ds.dtype == dtype, name
            assert ds.chunks[0] == 1, f"{name} must be chunked one frame at a time"
        assert f["frames/timestamps"].dtype == np.int64
        np.testing.assert_array_equal(f["frames/timestamps"][:], [0, 20833, 41667, 62500])
        assert f["camera/K"].shape == (3, 3) and f["camera/K"].dtype == np.float64
        np.testing.assert_array_equal(f["camera/K"][:], traj.intrinsics)
        np.testing.assert_array_equal(f["camera/poses"][:], traj.camera_poses[1:-1])
        assert f["objects/poses"].shape == (3, T, 4, 4) and f["objects/poses"].dtype == np.float64
        np.testing.assert_array_equal(f["objects/poses"][:], traj.object_poses[:, 1:-1])
        assert [s.decode() for s in f["objects/asset_id"][:]] == [o.asset_id for o in spec.objects]
        np.testing.assert_array_equal(f["objects/is_dynamic"][:], [True, False, False])
        assert f["objects/scale"].dtype == np.float32
        np.testing.assert_allclose(f["objects/scale"][:], [1.6, 1.2, 1.4], rtol=1e-6)
        assert dict(f.attrs) == {"fps": 48.0, "num_frames": T, "width": W, "height": H,
                                 "camera_motion": "linear"}


def test_passes_hold_plausible_values(rendered):
    """Not the fill values: an image with texture, finite depth on the dome, unit normals on surfaces."""
    path, timings, _ = rendered
    with h5py.File(path, "r") as f:
        rgb = f["frames/rgb"][:]
        depth = f["frames/depth"][:]
        normals = f["frames/normals"][:].astype(np.float32)
        coords = f["frames/object_coordinates"][:].astype(np.float32)
    assert rgb.std() > 10
    assert np.isfinite(depth).all() and depth.min() > 1.0, "floor and dome are hit by every camera ray"
    np.testing.assert_allclose(np.linalg.norm(normals, axis=-1), 1.0, atol=1e-2)
    assert coords.min() >= 0.0 and coords.max() <= 1.0 and coords.max() > 0.9
    assert timings["device"] == "CPU" and timings["num_frames"] == 4


def test_previews_are_written_per_frame(rendered):
    _, _, previews = rendered
    names = sorted(p.name for p in previews.iterdir())
    assert names == [f"{kind}_{k:04d}.png" for kind in ("frame", "passes") for k in range(4)]
