"""The tiny tracker overfits one sample that the real pipeline generated (smoke preset): Blender frames,
RIFE upsampling, ESIM events and rendered-geometry tracks, read back through the real loader."""

from eventkubric.loader import EventKubricDataset
from eventkubric.tracker.checkpoint import load_checkpoint
from eventkubric.tracker.evaluate import evaluate
from eventkubric.tracker.model import EtapStyleTracker
from eventkubric.tracker.train import read_log, train

OPTIONS = {"num_steps": 5, "num_events": 20_000, "traj_per_sample": 32}  # 6 smoke frames; frame 0 has no events


def test_tiny_tracker_overfits_a_generated_smoke_sample(generated_root, tiny_config, tmp_path):
    cfg = tiny_config
    cfg.train.steps = 60
    data = EventKubricDataset(generated_root, "train", **OPTIONS)
    train(cfg, data, tmp_path, progress=False)
    log = read_log(tmp_path)
    def late(key: str) -> float:
        return sum(r[key] for r in log[-5:]) / 5

    # measured: track loss 24.2 -> 17.4 (the smoke camera sweeps its whole path in 6 frames), visibility
    # 0.75 -> 0.04; both well inside these bounds
    assert late("track") < 0.85 * log[0]["track"]
    assert late("visibility") < 0.25 * log[0]["visibility"]
    model = EtapStyleTracker(cfg.model)
    model.load_state_dict(load_checkpoint(tmp_path / "checkpoints" / "last.pt")["model"])
    result = evaluate(model, EventKubricDataset(generated_root, "test", **OPTIONS))
    assert result["model"]["average_jaccard"] > result["zero_motion"]["average_jaccard"]
