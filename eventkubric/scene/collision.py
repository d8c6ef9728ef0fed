"""Collision shapes for PyBullet: the convex hull for convex assets, else a V-HACD convex decomposition.

`pybullet.vhacd` runs in a child process: it prints progress to stdout and can crash on odd meshes, and
neither may take the worker down. PyBullet reads the result (one OBJ object per convex part) as a compound.
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import trimesh

_VHACD_CHILD = (
    "import json, sys, pybullet\n"
    "args = json.loads(sys.argv[1])\n"
    "pybullet.vhacd(args['input'], args['output'], args['log'], **args['params'])\n"
)


def _write_parts(parts: list[trimesh.Trimesh], path: Path) -> None:
    lines, offset = [], 1
    for k, part in enumerate(parts):
        lines.append(f"o part_{k}")
        lines += [f"v {x:.8f} {y:.8f} {z:.8f}" for x, y, z in part.vertices]
        lines += [f"f {a + offset} {b + offset} {c + offset}" for a, b, c in part.faces]
        offset += len(part.vertices)
    path.write_text("\n".join(lines) + "\n")


def _read_parts(path: Path) -> int:
    return sum(1 for line in path.read_text().splitlines() if line.startswith("o "))


def _vhacd(mesh_path: Path, out_path: Path, params: dict, timeout_s: float) -> bool:
    """Run V-HACD in a child process; False when it crashed, timed out or wrote nothing usable."""
    args = {"input": str(mesh_path), "output": str(out_path), "log": str(out_path.with_suffix(".log")),
            "params": params}
    try:
        done = subprocess.run([sys.executable, "-c", _VHACD_CHILD, json.dumps(args)], capture_output=True,
                              timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return False
    out_path.with_suffix(".log").unlink(missing_ok=True)
    return done.returncode == 0 and out_path.is_file() and _read_parts(out_path) > 0


def build_collision(mesh: trimesh.Trimesh, mesh_path: Path, out_path: Path, is_solid: bool,
                    settings: dict) -> dict:
    """Write the collision OBJ for a normalised mesh; returns how it was made (for the cache metadata)."""
    hull = mesh.convex_hull
    if is_solid and mesh.volume / hull.volume >= settings["convex_tolerance"]:
        _write_parts([hull], out_path)
        return {"method": "convex_hull", "parts": 1}
    if _vhacd(mesh_path, out_path, dict(settings["vhacd"]), float(settings["timeout_s"])):
        return {"method": "vhacd", "parts": _read_parts(out_path)}
    warnings.warn(f"V-HACD failed on '{mesh_path}'; using its convex hull as the collision shape")
    _write_parts([hull], out_path)
    return {"method": "convex_hull_fallback", "parts": 1}


def collision_vertices(path: str) -> np.ndarray:
    """All vertices of a collision OBJ written by `build_collision` (they bound the collision shape)."""
    rows = [line.split()[1:4] for line in Path(path).read_text().splitlines() if line.startswith("v ")]
    return np.asarray(rows, dtype=np.float64)


def hull_points(mesh: trimesh.Trimesh) -> np.ndarray:
    """Convex-hull vertices: enough to bound the mesh under any rotation."""
    return np.asarray(mesh.convex_hull.vertices, dtype=np.float64)
