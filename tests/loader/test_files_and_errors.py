"""Split files, partial reads, and each kind of bad input."""

import h5py
import numpy as np
import pytest

from eventkubric.bench.synthetic_samples import dot_events, dot_tracks
from eventkubric.errors import ConfigError, DatasetError, SampleError
from eventkubric.loader import EventKubricDataset
from eventkubric.loader.sample_file import merge_ranges


def dot_sample():
    points = dot_tracks(6, 12)
    return dot_events(points), points, np.ones(points.shape[:2], bool)


def test_split_lines_accept_indices_stems_and_names(make_root):
    sample = dot_sample()
    root = make_root({3: sample, 12: sample, 7: sample}, (32, 32),
                     {"val": "# validation\n3\n\nsample_000012\nsample_000007.h5  # trailing note\n"
                             "samples/sample_000003.h5\n"})
    dataset = EventKubricDataset(root, "val", num_steps=4, num_events=6)
    assert [index for index, _ in dataset.entries] == [3, 12, 7, 3]
    assert [int(dataset[i]["index"]) for i in range(4)] == [3, 12, 7, 3]


def test_bad_split_line_and_missing_split_file_raise_dataset_error(make_root):
    root = make_root({0: dot_sample()}, (32, 32), {"train": "0\nsample_x\n"})
    with pytest.raises(DatasetError, match=r"train.txt:2: 'sample_x'"):
        EventKubricDataset(root, "train")
    with pytest.raises(DatasetError, match="test.txt: split file not found"):
        EventKubricDataset(root, "test")


def test_missing_sample_file_is_named_at_construction(make_root):
    root = make_root({0: dot_sample()}, (32, 32), {"train": "0\n5\n"})
    with pytest.raises(SampleError, match=r"sample_000005\.h5: sample file is missing \(1 of 2"):
        EventKubricDataset(root, "train")


@pytest.mark.parametrize("keep", [0.5, 0.02])
def test_truncated_sample_file_raises_sample_error_naming_it(make_root, keep):
    root = make_root({0: dot_sample()}, (32, 32))
    dataset = EventKubricDataset(root, "train", num_steps=4, num_events=6)
    path = root / "samples" / "sample_000000.h5"
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * keep)])
    with pytest.raises(SampleError, match=r"sample_000000\.h5: .*regenerate"):
        dataset[0]


def test_sample_missing_contract_keys_raises_sample_error(make_root):
    root = make_root({0: dot_sample()}, (32, 32))
    with h5py.File(root / "samples" / "sample_000000.h5", "a") as h5:
        del h5["events/ms_to_idx"]
        del h5.attrs["fps"]
    with pytest.raises(SampleError, match=r"missing events/ms_to_idx, attr fps"):
        EventKubricDataset(root, "train", num_steps=4)[0]


def test_events_outside_the_image_raise_sample_error(make_root):
    events, points, visible = dot_sample()
    events["x"][-1] = 40
    root = make_root({0: (events, points, visible)}, (32, 32))
    with pytest.raises(SampleError, match="events lie outside the 32x32 image"):
        EventKubricDataset(root, "train", num_steps=4, num_events=6)[0]


def test_only_the_needed_event_slices_are_read(make_root):
    """Corrupt events that no window covers are never read; a window that covers them sees them."""
    events, points, visible = dot_sample()
    first_window_start = np.searchsorted(events["t"], round(2 * 1e6 / 48), side="left") - 6
    events["x"][:first_window_start] = 60000
    root = make_root({0: (events, points, visible)}, (32, 32))
    item = EventKubricDataset(root, "train", num_steps=4, num_events=6)[0]
    assert item["num_events"].tolist() == [6, 6, 6, 6]
    with pytest.raises(SampleError, match="outside"):
        EventKubricDataset(root, "train", num_steps=4, num_events=7)[0]


def test_merge_ranges():
    assert merge_ranges([(5, 9), (0, 3), (2, 4), (9, 12), (20, 20)]) == [(0, 4), (5, 12)]


def test_too_few_frames_raise_sample_error(make_root):
    root = make_root({0: dot_sample()}, (32, 32))
    with pytest.raises(SampleError, match="has 12 frames, fewer than num_steps=24"):
        EventKubricDataset(root, "train")[0]


@pytest.mark.parametrize("options", [{"num_steps": 12}, {"num_steps": 4, "start_frame": 0}])
def test_a_first_step_at_frame_0_raises_sample_error(make_root, options):
    """Frame 0 has no events before it: its stack would be all zeros, silently."""
    root = make_root({0: dot_sample()}, (32, 32))
    with pytest.raises(SampleError, match="first step is frame 0.*num_steps <= 11 or start_frame >= 1"):
        EventKubricDataset(root, "train", **options)[0]
    assert EventKubricDataset(root, "train", num_steps=11)[0]["num_events"].shape == (11,)


@pytest.mark.parametrize("options, message", [
    ({"representation": "frames"}, "representation 'frames' is unknown"),
    ({"normalize": "max"}, "normalize 'max' is unknown"),
    ({"num_events": 0}, "num_events must be >= 1"),
    ({"flip_prob": 2.0}, "flip_prob"),
    ({"crop_size": (0, 4)}, "crop_size must be two positive ints"),
])
def test_bad_options_raise_config_error(make_root, options, message):
    root = make_root({0: dot_sample()}, (32, 32))
    with pytest.raises(ConfigError, match=message):
        EventKubricDataset(root, "train", **options)


def test_crop_larger_than_images_raises_config_error(make_root):
    root = make_root({0: dot_sample()}, (32, 32))
    with pytest.raises(ConfigError, match=r"crop_size \(40, 40\) exceeds the 32x32 images"):
        EventKubricDataset(root, "train", num_steps=4, crop_size=(40, 40))[0]
