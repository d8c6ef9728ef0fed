"""`eventkubric track`: a tracker checkpoint run on a real recording imported from the AEDAT4 fixture,
from user queries or a grid, at the loader's etap-protocol stacks; tracks.npz and the video written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from eventkubric.cli import main
from eventkubric.tracker.checkpoint import save_checkpoint
from eventkubric.tracker.variants import build_tracker

AEDAT4 = Path(__file__).parents[1] / "dataset" / "data" / "real" / "evl_sample.aedat4"
STEPS = ["--num-steps", "6", "--start-frame", "1", "--frame-stride", "1", "--num-events", "2000"]


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("real") / "rec.h5"
    assert main(["import", str(AEDAT4), str(out)]) == 0
    return out


@pytest.fixture
def checkpoint(tmp_path, tiny_config) -> Path:
    path = tmp_path / "last.pt"
    save_checkpoint(path, {"config": tiny_config.to_dict(), "model": build_tracker(tiny_config.model).state_dict(),
                           "step": 0})
    return path


def test_tracks_from_user_queries_are_written_with_a_video(tmp_path, recording, checkpoint, capsys):
    queries = tmp_path / "queries.txt"
    queries.write_text("# t_us x y\n21053 100 80\n60000, 200.5, 150\n")
    out = tmp_path / "tracked"
    assert main(["track", str(recording), "--checkpoint", str(checkpoint), "--out", str(out),
                 "--queries", str(queries), *STEPS]) == 0
    assert "tracked 2 points over 6 steps (etap_style model)" in capsys.readouterr().out
    with np.load(out / "tracks.npz", allow_pickle=False) as saved:
        assert saved["tracks"].shape == (2, 6, 2) and saved["visible"].shape == (2, 6)
        assert np.isfinite(saved["tracks"]).all()
        assert saved["timestamps_us"].tolist() == [round(k * 1e6 / 47.5) for k in range(1, 7)]
        assert saved["queries"].tolist() == [[21053, 100, 80], [60000, 200.5, 150]]
    assert (out / "tracks.mp4").stat().st_size > 0


def test_a_grid_by_default_and_bad_queries_or_checkpoints_are_one_line(tmp_path, recording, checkpoint, capsys):
    assert main(["track", str(recording), "--checkpoint", str(checkpoint), "--out", str(tmp_path / "g"),
                 "--grid", "3", *STEPS]) == 0
    with np.load(tmp_path / "g" / "tracks.npz", allow_pickle=False) as saved:
        assert saved["tracks"].shape == (9, 6, 2)
    outside = tmp_path / "outside.txt"
    outside.write_text("0 400 10\n")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    capsys.readouterr()
    for extra, message in ((["--checkpoint", str(checkpoint), "--queries", str(outside)], "outside the 346x260"),
                           (["--checkpoint", str(bad)], "cannot be read")):
        assert main(["track", str(recording), "--out", str(tmp_path / "x"), *extra, *STEPS]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_a_published_etap_state_dict_tracks_a_recording(tmp_path, recording, capsys):
    """ETAP's checkpoint layout (a plain state dict, here of fresh weights; ~30 s: the model runs at its
    own resolution)."""
    import torch

    from eventkubric.tracker.etap_model import EtapModel

    torch.save(EtapModel().state_dict(), tmp_path / "etap.pth")
    assert main(["track", str(recording), "--checkpoint", str(tmp_path / "etap.pth"), "--out", str(tmp_path / "t"),
                 "--grid", "2", "--num-steps", "8", "--start-frame", "1", "--frame-stride", "1"]) == 0
    assert "(etap model)" in capsys.readouterr().out
    with np.load(tmp_path / "t" / "tracks.npz", allow_pickle=False) as saved:
        assert saved["tracks"].shape == (4, 8, 2) and np.isfinite(saved["tracks"]).all()
