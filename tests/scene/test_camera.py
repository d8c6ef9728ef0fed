"""Camera motions (Kubric MOVi-F), per-frame poses in OpenCV axes and the pinhole intrinsics."""

import numpy as np
import pytest

from eventkubric.config.settings import CameraConfig, load_config
from eventkubric.errors import ConfigError, SimulationError
from eventkubric.generate.chain import SampleKey, Scene, run_chain
from eventkubric.scene import camera_poses, intrinsics
from eventkubric.scene.camera import clip_duration_s, peak_turn_rate, sample_camera
from eventkubric.scene.spec import CameraSpec
from eventkubric.seeding import stage_rng

T = 6
DURATION_S = 95 / 48  # the paper clip's: 96 frames at 48 fps


def _cameras(n, **overrides):
    cfg = CameraConfig(**overrides)
    return [sample_camera(stage_rng(7, i, "scene"), cfg, 64, 48, DURATION_S) for i in range(n)]


def _project(K, pose, point):
    cam = np.linalg.inv(pose) @ np.append(point, 1.0)
    return (K @ cam[:3])[:2] / cam[2], cam[2]


def _target(camera, row):
    f = (row - 1) / (T - 1)  # row r is frame r - 1; frame 0 at the start, frame T - 1 at the end
    return np.array(camera.look_at_start) + f * (np.array(camera.look_at_end) - np.array(camera.look_at_start))


@pytest.mark.parametrize("motion_p", [1.0, 0.0])
def test_every_pose_looks_at_its_target_with_world_up_up(motion_p):
    for camera in _cameras(20, linear_probability=motion_p):
        K = intrinsics(camera)
        poses = camera_poses(camera, T)
        assert poses.shape == (T + 2, 4, 4)
        for row, pose in enumerate(poses):
            R = pose[:3, :3]
            assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) == pytest.approx(1.0)
            pixel, depth = _project(K, pose, _target(camera, row))
            assert depth > 0
            assert np.allclose(pixel, [(64 - 1) / 2, (48 - 1) / 2], atol=1e-9)
            above, _ = _project(K, pose, _target(camera, row) + [0, 0, 0.5])
            assert above[1] < pixel[1]  # world up is image up (y down)


def test_linear_moves_at_most_four_metres_and_stays_in_the_shell():
    cameras = _cameras(300, linear_probability=1.0)
    lengths = []
    for camera in cameras:
        assert camera.motion == "linear"
        start, end = np.array(camera.position_start), np.array(camera.position_end)
        for point in (start, end):
            assert 8.0 <= np.linalg.norm(point) <= 12.0 and point[2] > 0.1
        lengths.append(np.linalg.norm(end - start))
        assert camera.look_at_start == camera.look_at_end == (0.0, 0.0, 0.0)
        poses = camera_poses(camera, T)
        assert np.allclose(poses[1, :3, 3], start) and np.allclose(poses[-2, :3, 3], end)
        steps = np.diff(poses[:, :3, 3], axis=0)
        assert np.allclose(steps, steps[0])  # constant velocity
    assert max(lengths) <= 4.0 and np.mean(lengths) == pytest.approx(2.0, abs=0.3)


def test_panning_keeps_the_position_and_moves_the_look_at_point():
    for camera in _cameras(100, linear_probability=0.0):
        assert camera.motion == "panning"
        poses = camera_poses(camera, T)
        assert np.allclose(poses[:, :3, 3], poses[0, :3, 3])
        start, end = np.array(camera.look_at_start), np.array(camera.look_at_end)
        assert not np.allclose(poses[0, :3, 2], poses[-1, :3, 2])
        # the look-at line passes through the unit ball and starts (either end) in the ball of radius 4, z < 1
        u = np.clip(np.dot(-start, end - start) / np.dot(end - start, end - start), 0.0, 1.0)
        assert np.linalg.norm(start + u * (end - start)) <= 1.0 + 1e-9
        assert any(np.linalg.norm(p) <= 4.0 and p[2] < 1.0 for p in (start, end))
        assert np.linalg.norm(end - start) <= 1.5 * (4.0 + 1.0)


def test_motion_kinds_follow_the_linear_probability():
    kinds = [c.motion for c in _cameras(400, linear_probability=0.6)]
    assert 0.53 < kinds.count("linear") / len(kinds) < 0.67


def test_intrinsics_match_35mm_on_32mm_sensor():
    camera = _cameras(1)[0]
    K = intrinsics(camera)
    assert K[0, 0] == pytest.approx(35 / 32 * 64) and K[1, 1] == K[0, 0]
    # a ray at half the horizontal field of view hits the outer edge of the last pixel column
    half_fov = np.arctan(16 / 35)
    x = K[0, 0] * np.tan(half_fov) + K[0, 2]
    assert x == pytest.approx(64 - 0.5)


def test_camera_sampling_is_reproducible_and_seed_dependent():
    cfg = CameraConfig()
    a = sample_camera(stage_rng(0, 0, "scene"), cfg, 64, 64, DURATION_S)
    b = sample_camera(stage_rng(0, 0, "scene"), cfg, 64, 64, DURATION_S)
    c = sample_camera(stage_rng(1, 0, "scene"), cfg, 64, 64, DURATION_S)
    assert a == b and a != c


def _fixed_camera(position, look_from, look_to):
    return CameraSpec(focal_mm=35.0, sensor_width_mm=32.0, width=64, height=64, motion="panning",
                      position_start=position, position_end=position, look_at_start=look_from, look_at_end=look_to)


def test_turn_rate_of_a_level_pan_is_its_angular_speed():
    """Looking along a line 10 m away from -1 m to +1 m: the view turns fastest mid-path, at
    d/df atan((2f - 1) / 10) = 0.2 rad over the clip's duration."""
    camera = _fixed_camera((0.0, 0.0, 0.0), (10.0, -1.0, 0.0), (10.0, 1.0, 0.0))
    assert peak_turn_rate(camera, 2.0) == pytest.approx(np.degrees(0.2) / 2.0, rel=1e-3)
    assert peak_turn_rate(camera, 2.0) == pytest.approx(peak_turn_rate(camera, 2.0, steps=4096), rel=1e-3)


def test_turn_rate_counts_the_roll_of_a_view_passing_straight_down():
    """The same sweep seen from 10 m above passes 1 cm beside the nadir: the view tilts as slowly as the
    level pan turns, but with world z up the image rolls half a turn within ~1 % of the clip."""
    overhead = _fixed_camera((0.0, 0.0, 10.0), (-1.0, 0.01, 0.0), (1.0, 0.01, 0.0))
    level = _fixed_camera((0.0, 0.0, 0.0), (10.0, -1.0, 0.0), (10.0, 1.0, 0.0))
    assert peak_turn_rate(overhead, 2.0) > 20 * peak_turn_rate(level, 2.0)


def test_a_path_turning_faster_than_max_turn_rate_is_redrawn_keeping_its_kind():
    free = _cameras(100, max_turn_rate=0.0)
    limited = _cameras(100, max_turn_rate=20.0)
    rates = [peak_turn_rate(c, DURATION_S) for c in free]
    assert 3 <= sum(r > 20.0 for r in rates) <= 50  # the draws this limit acts on
    assert all(peak_turn_rate(c, DURATION_S) <= 20.0 for c in limited)
    assert [c.motion for c in limited] == [c.motion for c in free]  # the linear : panning split is kept
    assert all(a == b for a, b, r in zip(free, limited, rates) if r <= 20.0)  # the others are untouched


def test_no_path_under_max_turn_rate_is_a_retryable_error():
    with pytest.raises(SimulationError, match="max_turn_rate"):
        _cameras(1, max_turn_rate=1e-6, clearance_tries=2)


def test_clip_duration_is_the_same_at_every_frame_rate():
    assert clip_duration_s(96, 48.0) == clip_duration_s(761, 384.0) == 95 / 48


def test_negative_max_turn_rate_is_refused_naming_the_key():
    with pytest.raises(ConfigError, match="scene.camera.max_turn_rate"):
        load_config("smoke", overrides=["scene.camera.max_turn_rate=-1"])


def test_the_paper_preset_redraws_a_spinning_camera():
    """Paper sample 754 of seed 11: MOVi-F's panning view passes by the nadir and rolls at ~3,000 deg/s."""
    key = SampleKey(11, 754)

    def camera(*overrides):
        cfg = load_config("eventkubric", overrides=["render.width=32", "render.height=32", *overrides])
        spec = run_chain([Scene()], key, cfg, key)
        return spec.camera, clip_duration_s(spec.num_frames, spec.fps)

    movi_f, duration = camera("scene.camera.max_turn_rate=0")
    ours, _ = camera()
    assert peak_turn_rate(movi_f, duration) > 1000
    assert peak_turn_rate(ours, duration) <= load_config("eventkubric").scene.camera.max_turn_rate
    assert ours.motion == movi_f.motion == "panning"
