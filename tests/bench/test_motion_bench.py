"""`bench motion`: the schedule's figures of rendered frames, their flows scaled to the preset's size."""

import numpy as np
import pytest

from eventkubric.bench.motion import frame_motion, measure, summary
from eventkubric.config.settings import load_config
from eventkubric.generate.chain import SampleKey


def _frames(flows_px: list[float], size: int = 8) -> dict[str, np.ndarray]:
    """len(flows)+1 frames; in interval k one pixel moves by flows_px[k]; depth 2 m except one 0.3 m pixel."""
    t = len(flows_px) + 1
    frames = {"forward_flow": np.zeros((t, size, size, 2), np.float32),
              "backward_flow": np.zeros((t, size, size, 2), np.float32),
              "depth": np.full((t, size, size), 2.0, np.float32),
              "timestamps": np.round(np.arange(t) * 1e6 / 48).astype(np.int64)}
    for k, flow in enumerate(flows_px):
        frames["forward_flow"][k, 1, 2] = (0.0, flow)
    frames["depth"][1, 0, 0], frames["depth"][2, 0, 1] = 0.3, np.inf
    return frames


def test_flows_are_scaled_to_the_preset_size_before_the_schedule():
    cfg = load_config("eventkubric")  # 512 px wide, cap 64
    figures = frame_motion(_frames([1.0, 10.0, 4.0]), cfg, scale=8.0)  # 8, 80 and 32 px at 512 px
    assert figures["intervals"] == 3 and figures["capped_intervals"] == 1
    assert figures["max_motion_px"] == pytest.approx(80.0) and figures["median_interval_motion_px"] == 32.0
    assert figures["max_step_px"] == pytest.approx(80.0 / 64)
    assert figures["excess_fraction"] == pytest.approx(1 / (3 * 64))
    assert figures["min_depth_m"] == pytest.approx(0.3)


def test_the_summary_counts_capped_scenes_and_intervals():
    rows = [{"before": {"capped_intervals": c, "intervals": 95, "excess_fraction": f, "max_motion_px": m,
                        "clearance_m": d}, "turn_rate_deg_s": {"before": r}}
            for c, f, m, d, r in ((0, 0.0, 20.0, 2.0, 3054.8), (17, 0.09, 9e5, 0.0, 12.0))]
    assert summary(rows, "before") == {"scenes_capped": 1, "intervals_capped": 17, "intervals": 190,
                                       "excess_fraction_mean": pytest.approx(0.045), "max_motion_px": 9e5,
                                       "max_turn_rate_deg_s": 3054.8, "min_clearance_m": 0.0}


def test_a_spinning_movi_f_camera_is_capped_and_its_turn_rate_redraw_is_rendered_again():
    """Paper sample 754 of seed 11: MOVi-F's panning view rolls past the nadir (~3,000 deg/s), far from
    every object, so only the turn rate redraws it, in the scene stage; `measure` must render the redraw."""
    (row,) = measure([SampleKey(11, 754)], size=16)
    limit = load_config("eventkubric").scene.camera.max_turn_rate
    assert row["turn_rate_deg_s"]["before"] > 1000 and row["turn_rate_deg_s"]["after"] <= limit
    assert row["after"]["redraws"] == 0  # the clearance kept it ...
    assert row["before"]["capped_intervals"] > 0 and row["after"]["capped_intervals"] == 0  # ... the cap did not
