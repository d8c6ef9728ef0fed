"""Stage 3: Blender Cycles render of one sample (beauty + annotation passes) into the sample file.

`render_sample` is imported lazily so that importing this package (e.g. for the CLI's config checks)
does not load Blender.
"""

from __future__ import annotations

__all__ = ["render_sample"]


def __getattr__(name: str):
    if name == "render_sample":
        from eventkubric.render.stage import render_sample

        return render_sample
    raise AttributeError(f"module 'eventkubric.render' has no attribute '{name}'")
