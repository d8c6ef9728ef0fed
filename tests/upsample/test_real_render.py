"""Independent evidence from Blender: a smoke scene rendered at 2x the frame rate, odd frames rebuilt."""

import h5py
import hdf5plugin  # noqa: F401  (registers the Blosc filter the sample file uses)
import numpy as np
import pytest

from eventkubric.bench.interpolator_scores import evaluate_interpolators
from eventkubric.bench.upsample import render_frames
from eventkubric.upsample import upsample_frames


@pytest.fixture(scope="module")
def render_2x(tmp_path_factory, smoke_config):
    """Smoke scene 0 at 96 fps (2x the smoke preset's 48), 64 px, 5 frames, denoised 16-spp beauty."""
    path = tmp_path_factory.mktemp("render2x") / "sample.h5"
    render_frames(smoke_config, path, size=64, num_frames=5, fps=2 * smoke_config.render.fps, samples=16)
    return path


@pytest.fixture(scope="module")
def smoke_config():
    from eventkubric.config.settings import load_config

    return load_config("smoke")


def test_rife_beats_linear_on_rendered_in_between_frames(render_2x):
    with h5py.File(render_2x) as f:
        motion = np.linalg.norm(f["frames/forward_flow"][:], axis=-1).max()
        assert motion > 3.0  # the scene really moves, else the comparison says nothing
        scores = evaluate_interpolators(f["frames"])
    assert scores["rife"]["frames"] == 2
    assert scores["rife"]["psnr_db"] > scores["linear"]["psnr_db"] + 6.0, scores
    assert scores["rife"]["log_luminance_mae"] < 0.5 * scores["linear"]["log_luminance_mae"], scores
    assert scores["flow"]["psnr_db"] > scores["linear"]["psnr_db"] + 6.0, scores


def test_stream_over_a_rendered_sample_file_meets_the_bound(render_2x, smoke_config):
    with h5py.File(render_2x) as f:
        frames = f["frames"]
        stream = list(upsample_frames(frames, smoke_config))
        rendered_t = frames["timestamps"][:]
        fwd, bwd = frames["forward_flow"][:], frames["backward_flow"][:]
        radiance = frames["radiance"][:]
    times = np.array([t for t, _ in stream])
    assert np.all(np.diff(times) > 0) and set(rendered_t) <= set(times.tolist())
    for k in range(len(rendered_t) - 1):
        inside = (times >= rendered_t[k]) & (times < rendered_t[k + 1])
        peak = max(np.linalg.norm(fwd[k], axis=-1).max(), np.linalg.norm(bwd[k + 1], axis=-1).max())
        assert inside.sum() == max(1, int(np.ceil(peak)))  # steps of at most 1 px, and no more than needed
    for t_us, image in stream:
        assert image.shape == radiance.shape[1:] and image.dtype == np.float32 and np.all(image >= 0)
        if t_us in rendered_t:
            assert np.array_equal(image, radiance[list(rendered_t).index(t_us)].astype(np.float32))


def test_the_first_frames_of_a_longer_clip_keep_its_motion_per_frame(tmp_path, smoke_config):
    """The throughput scenes: 2 rendered frames moving as the first frames of a 96-frame clip do."""
    import copy

    from tests.helpers.stages import sample_scene, simulate

    path = tmp_path / "clip.h5"
    render_frames(smoke_config, path, size=16, num_frames=2, fps=smoke_config.render.fps, samples=1,
                  clip_frames=96)
    cfg = copy.deepcopy(smoke_config)
    cfg.render.width = cfg.render.height = 16
    cfg.render.num_frames = 96
    spec = sample_scene(cfg, 0, 0)
    full = simulate(spec, cfg)
    with h5py.File(path) as f:
        assert f["frames/rgb"].shape[0] == 2
        np.testing.assert_allclose(f["camera/poses"][:], full.camera_poses[1:3])
        np.testing.assert_allclose(f["objects/poses"][:], full.object_poses[:, 1:3])


@pytest.mark.parametrize("interpolator", ["exact", "rife"])
def test_intervals_in_lanes_give_the_same_stream_and_run_side_by_side(render_2x, smoke_config, monkeypatch,
                                                                      interpolator):
    """gen fills a worker's cores with intervals interpolated at once; each interval is still computed
    whole by one interpolator on upsample.threads threads, so the stream is bit-identical."""
    import copy
    import threading

    from eventkubric.upsample import stream as stream_module
    from eventkubric.upsample.schedule import MotionTally

    cfg = copy.deepcopy(smoke_config)
    cfg.upsample.interpolator, cfg.upsample.device = interpolator, "cpu"
    threads_seen: set[str] = set()
    real = stream_module.make_interpolator

    def recording(name, ucfg):
        inner = real(name, ucfg)

        def call(pair, fractions):
            threads_seen.add(threading.current_thread().name)
            return inner(pair, fractions)
        call.needs_depth = inner.needs_depth
        return call

    monkeypatch.setattr(stream_module, "make_interpolator", recording)
    runs = {}
    for lanes in (1, 2):
        tally = MotionTally(cfg.upsample.max_motion_px)
        with h5py.File(render_2x) as f:
            runs[lanes] = ([(t, image.tobytes()) for t, image in upsample_frames(f["frames"], cfg, tally, lanes)],
                           tally.attrs())
        if lanes == 1:
            assert threads_seen == {threading.main_thread().name}
            threads_seen.clear()
    assert len(runs[1][0]) > 5 and runs[2] == runs[1]
    assert len({name for name in threads_seen if name.startswith("upsample")}) == 2  # two intervals at once
