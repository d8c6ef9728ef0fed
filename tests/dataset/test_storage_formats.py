"""Format 2 (quantised annotations, millisecond-block events) read by every reader exactly as format 1 of
the same samples, within the stated error; `validate` checks both formats; a reader meeting an encoding it
does not know fails loudly."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from eventkubric.cli import main
from eventkubric.contract.codecs import read_frames
from eventkubric.contract.event_window import read_events
from eventkubric.contract.schema import ENCODINGS, FORMAT_VERSION
from eventkubric.dataset.checks import check_sample
from eventkubric.dataset.pack import sample_path
from eventkubric.errors import SampleError
from eventkubric.loader.dataset import EventKubricDataset


def test_every_reader_gives_format_1_results_on_format_2(synthetic_dataset, current_format_dataset, tmp_path,
                                                         capsys):
    for index in range(4):
        old, new = sample_path(synthetic_dataset, index), sample_path(current_format_dataset, index)
        with h5py.File(old) as a, h5py.File(new) as b:
            assert b.attrs["format_version"] == FORMAT_VERSION and "x" not in b["events"]
            np.testing.assert_array_equal(read_events(b), read_events(a))
            for key, encoding in ENCODINGS.items():
                assert b[key].dtype == np.dtype(encoding.dtype) and b[key].attrs["encoding"] == encoding.name
                absolute = encoding.error_units == "px"
                tolerance = {"atol" if absolute else "rtol": encoding.max_error}
                np.testing.assert_allclose(read_frames(b[key]), a[key][:], **tolerance)
    outputs = []
    for root in (synthetic_dataset, current_format_dataset):
        assert main(["validate", str(root)]) == 0
        assert "PASS: 4/4" in capsys.readouterr().out
        assert main(["stats", str(root), "--out", str(tmp_path / root.name / "plots")]) == 0
        outputs.append(capsys.readouterr().out.replace(str(tmp_path / root.name), "OUT"))
        assert main(["export-etap", str(root), str(tmp_path / root.name / "etap")]) == 0
        assert main(["preview", str(sample_path(root, 0)), "--out", str(tmp_path / root.name / "p.gif")]) == 0
    assert outputs[0] == outputs[1]
    gifs = [(tmp_path / root.name / "p.gif").read_bytes() for root in (synthetic_dataset, current_format_dataset)]
    assert gifs[0] == gifs[1]
    old_etap, new_etap = (tmp_path / root.name / "etap" for root in (synthetic_dataset, current_format_dataset))
    for old in old_etap.rglob("*.npz"):
        a, b = np.load(old), np.load(new_etap / old.relative_to(old_etap))
        assert all(np.array_equal(a[k], b[k]) for k in "xytp")
    for old in old_etap.rglob("data.hdf5"):
        new = new_etap / old.relative_to(old_etap)
        with h5py.File(old) as a, h5py.File(new) as b:
            assert np.array_equal(a["rgba"][:], b["rgba"][:]) and b["depth"].dtype == a["depth"].dtype
            np.testing.assert_allclose(b["depth"][:], a["depth"][:], rtol=2 ** -11)
            np.testing.assert_allclose(b["forward_flow"][:], a["forward_flow"][:], atol=1 / 128)


def test_the_loader_gives_identical_items_from_both_formats(synthetic_dataset, current_format_dataset):
    items = [EventKubricDataset(root, "train", num_steps=4, num_events=20)[0]
             for root in (synthetic_dataset, current_format_dataset)]
    assert items[0].keys() == items[1].keys()
    for key, value in items[0].items():
        assert np.array_equal(np.asarray(value), np.asarray(items[1][key])), key


def _encoding(key, value):
    def apply(h5):
        h5[key].attrs["encoding"] = value
    return apply


def _pixel_outside(h5):
    step = h5["events/pixel_step"][:]
    step[-1] += 2 * h5.attrs["width"] * h5.attrs["height"]
    h5["events/pixel_step"][:] = step


@pytest.mark.parametrize("mutate, message", [
    (_encoding("frames/forward_flow", "float16"), "encoding attrs"),
    (lambda h5: h5["frames/depth"].attrs.__setitem__("scale", 2.0), "encoding attrs"),
    (_pixel_outside, "outside the image"),
    (lambda h5: h5["events"].attrs.__setitem__("encoding", "zigzag"), "encoding='zigzag'"),
    (lambda h5: h5["events"].attrs.__setitem__("width", 31), "width=31"),
])
def test_format_2_corruption_is_detected(current_format_dataset, mutate, message):
    path = sample_path(current_format_dataset, 1)
    with h5py.File(path, "r+") as h5:
        mutate(h5)
    report = check_sample(path)
    assert not report.ok and any(message in p for p in report.problems), report.problems


def test_unknown_encodings_fail_loudly(current_format_dataset):
    path = sample_path(current_format_dataset, 0)
    with h5py.File(path, "r+") as h5:
        h5["events"].attrs["encoding"] = "zigzag"
        h5["frames/forward_flow"].attrs["encoding"] = "jpeg"
    with pytest.raises(SampleError, match="encoding 'zigzag', which this reader does not know"):
        read_events(path)
    with h5py.File(path) as h5, pytest.raises(SampleError, match="encoding 'jpeg'"):
        read_frames(h5["frames/forward_flow"], 0)


def test_damaged_bytes_in_the_event_streams_are_detected(current_format_dataset):
    path = sample_path(current_format_dataset, 1)
    with h5py.File(path) as h5:
        info = h5["events/t_step"].id.get_chunk_info(0)
    with open(path, "r+b") as handle:
        handle.seek(info.byte_offset + info.size // 2)
        original = handle.read(4)
        handle.seek(-4, 1)
        handle.write(bytes(b ^ 0x5A for b in original))
    report = check_sample(path)
    assert not report.ok and "unreadable" in report.problems[0], report.problems


def test_the_tracker_profile_keeps_no_optional_annotation(tmp_path, sample_writer):
    from eventkubric.config.settings import load_config
    from tests.dataset.conftest import to_current_format

    cfg = load_config("smoke")
    cfg.output.annotations = ["tracker"]
    cfg.check("")
    assert cfg.output.annotations == []
    path = to_current_format(sample_writer(tmp_path / "s.h5", annotations=cfg.output.annotations))
    with h5py.File(path) as h5:
        assert sorted(h5["frames"]) == ["rgb", "timestamps"]
        assert json.loads(h5.attrs["config"])["output"]["annotations"] == []
    assert check_sample(path).ok


@pytest.mark.parametrize("interpolator", ["rife", "exact"])
def test_events_simulated_again_from_either_format_are_identical(synthetic_dataset, current_format_dataset,
                                                                 interpolator):
    """Format 2 stores radiance unchanged; the synthetic flows are whole pixels, which 1/64 px holds
    exactly, so even `exact` (which warps with the flows) gives the same events. On rendered samples the
    flows are not whole pixels and `exact` moves events by a few us (docs/data.md, "Storage")."""
    from eventkubric.config.settings import load_config
    from eventkubric.contract.codecs import decoded_frames
    from eventkubric.bench.events_in_memory import EventsInMemory
    from eventkubric.generate.chain import Upsample, generator

    cfg = load_config("smoke", overrides=[f"upsample.interpolator={interpolator}"])
    simulated, radiance = [], []
    for root in (synthetic_dataset, current_format_dataset):
        with h5py.File(sample_path(root, 0)) as h5:
            radiance.append(h5["frames/radiance"][:])
            stream = Upsample().run(decoded_frames(h5["frames"]), cfg, generator("upsample", 0, 0))
            simulated.append(EventsInMemory("cpu").run(stream, cfg, generator("events", 0, 0))[0])
    assert radiance[1].dtype == np.float16 and np.array_equal(radiance[0], radiance[1])
    assert len(simulated[0]) > 100 and np.array_equal(simulated[0], simulated[1])
