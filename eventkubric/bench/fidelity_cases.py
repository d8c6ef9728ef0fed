"""What `bench fidelity` scores: its scenes and upsampler variants (plain data, so the CLI can offer them
as choices without importing torch)."""

from eventkubric.config.settings import UpsampleConfig

# (name, seed, overrides): the camera motions of the paper, and a scene crowded with thrown objects
SCENES = (("linear", 0, ["scene.camera.linear_probability=1"]),
          ("panning", 0, ["scene.camera.linear_probability=0"]),
          ("dynamic", 1, ["scene.camera.linear_probability=1", "scene.dynamic_objects=[3, 3]"]))
# variant -> upsample keys; the one that matches UpsampleConfig's defaults is reported as "default"
VARIANTS = {"rife_midpoint": {"interpolator": "rife", "rife_mode": "midpoint", "rife_blend": "visibility"},
            "rife_midpoint_time_blend": {"interpolator": "rife", "rife_mode": "midpoint", "rife_blend": "time"},
            "rife_midpoint_scale2": {"interpolator": "rife", "rife_mode": "midpoint", "rife_scale": 2.0},
            "rife_midpoint_scale4": {"interpolator": "rife", "rife_mode": "midpoint", "rife_scale": 4.0},
            "exact": {"interpolator": "exact"},
            # the default's step halved: how far the stream's own events are from converged in its step
            "exact_half_step": {"interpolator": "exact", "max_motion_px": UpsampleConfig().max_motion_px / 2},
            "rife_per_frame": {"interpolator": "rife", "rife_mode": "per_frame"},
            "flow": {"interpolator": "flow"},
            "linear": {"interpolator": "linear"}}
