"""Stage 4: adaptive temporal upsampling of the rendered frames until consecutive frames move <= 1 px.

`upsample_frames(frames, cfg)` streams (t_us, linear radiance) with interpolated frames from the RIFE HDv3
network (`RIFE`), the rendered-flow warper or a cross-fade; `evaluate_interpolators` scores them on a
2x-rate render. Weights: `eventkubric install-weights` (`make install`).
"""

from eventkubric.upsample.evaluate import evaluate_interpolators
from eventkubric.upsample.rife import RIFE
from eventkubric.upsample.stream import upsample_frames

__all__ = ["RIFE", "evaluate_interpolators", "upsample_frames"]
