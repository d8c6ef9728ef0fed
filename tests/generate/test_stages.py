"""The stage chain and the Config/Runtime split: what defines a dataset, what a job carries, and that gen
and `eventkubric render` run the same stages."""

from __future__ import annotations

import dataclasses
import json
import pickle

import h5py
import hdf5plugin  # noqa: F401
import numpy as np
import pytest

from eventkubric.config.runtime import Runtime, with_runtime
from eventkubric.config.settings import load_config, load_settings, settings_from_dict
from eventkubric.contract.codecs import encode, read_frames
from eventkubric.contract.schema import RGB
from eventkubric.dataset.digest import content_digests
from eventkubric.errors import ConfigError
from eventkubric.generate.task import SampleJob, build_sample


def test_config_dict_holds_no_runtime_setting():
    cfg, runtime = load_settings("smoke", overrides=["render.threads=3"])
    stored = cfg.to_dict()
    for section in dataclasses.asdict(runtime):
        assert not set(dataclasses.asdict(runtime)[section]) & set(stored[section]), section
    assert runtime.render.threads == 3


def test_runtime_keys_are_set_where_users_always_wrote_them_and_checked_the_same_way():
    with pytest.raises(ConfigError, match="render.threads"):
        load_settings("smoke", overrides=["render.threads=-1"])
    with pytest.raises(ConfigError, match="render.threads"):
        load_settings("smoke", overrides=["render.threads=two"])
    with pytest.raises(ConfigError, match="runtime settings"):
        load_config("smoke", overrides=["render.threads=2"])  # would be dropped: refused instead


def test_recorded_settings_keep_the_layout_and_read_back():
    cfg, runtime = load_settings("smoke", overrides=["render.threads=3"])
    recorded = with_runtime(cfg.to_dict(), runtime)
    assert recorded["render"]["threads"] == 3 and recorded["render"]["width"] == cfg.render.width
    assert settings_from_dict(json.loads(json.dumps(recorded))) == (cfg, runtime)


def _job(tmp_path, cfg, threads=1) -> SampleJob:
    return SampleJob(str(tmp_path), 0, cfg, Runtime(), "train", threads)


def test_a_pickled_job_makes_the_same_sample_in_a_worker_and_render_uses_the_same_first_stages(tmp_path):
    from eventkubric.generate.render_command import render_scene_file
    from eventkubric.generate.worker import WorkerProcess

    cfg = load_config("smoke", overrides=["render.num_frames=3", "render.width=32", "render.height=32"])
    job = pickle.loads(pickle.dumps(_job(tmp_path / "a", cfg)))
    assert job.config == cfg
    (tmp_path / "a" / "work").mkdir(parents=True)
    packed, timings = build_sample(job, cfg.dataset.seed, 0, tmp_path / "a" / "work")
    assert set(timings) == {"scene", "simulate", "render", "upsample", "events", "tracks", "pack"}

    (tmp_path / "b" / "samples").mkdir(parents=True)
    worker = WorkerProcess(threads=1)
    try:
        outcome = worker.run(_job(tmp_path / "b", cfg))
    finally:
        worker.stop(kill=False)
    assert outcome.status == "done", outcome.errors
    rendered = tmp_path / "render.h5"
    render_scene_file(cfg, Runtime(), cfg.dataset.seed, rendered)

    with h5py.File(packed) as here, h5py.File(tmp_path / "b" / "samples" / "sample_000000.h5") as there, \
            h5py.File(rendered) as render:
        assert content_digests(here) == content_digests(there)
        assert here.attrs["config"] == there.attrs["config"] == render.attrs["config"]
        for name in here["frames"]:  # the packed sample stores the rendered values in its own encodings
            key = f"frames/{name}"
            if key == RGB.key:  # format 3 derives it from the stored radiance on read, exactly
                assert np.array_equal(read_frames(here[key]), render[key][()])
                continue
            assert np.array_equal(here[key][()], encode(key, render[key][()]), equal_nan=True), name


def test_the_upsample_stage_records_the_motion_when_its_stream_ends(tmp_path):
    from eventkubric.generate.chain import Upsample

    cfg = load_config("smoke", overrides=["upsample.interpolator=linear", "upsample.max_subframes=8"])
    frames = {"radiance": np.ones((3, 16, 16, 3), np.float32), "depth": np.ones((3, 16, 16), np.float32),
              "forward_flow": np.zeros((3, 16, 16, 2), np.float32),
              "backward_flow": np.zeros((3, 16, 16, 2), np.float32), "timestamps": np.array([0, 20833, 41667])}
    frames["forward_flow"][0, 2, 2] = (2.0, 0.0)
    frames["forward_flow"][1, 2, 2] = (0.0, 100.0)  # 100 px: 8 sub-frames of 12.5 px
    with h5py.File(tmp_path / "work.h5", "w") as h5:
        stream = Upsample(h5=h5).run(frames, cfg, np.random.default_rng(0))
        next(stream)
        assert "motion_capped_intervals" not in h5.attrs  # written once the whole stream is known
        list(stream)
        assert h5.attrs["motion_capped_intervals"] == 1 and h5.attrs["motion_max_step_px"] == 12.5
        assert h5.attrs["motion_excess_fraction"] == pytest.approx(1 / (2 * 16 * 16))
