"""Config loading: presets, overrides, and one rejection test per kind of bad input."""

import subprocess
import sys

import pytest

from eventkubric.config.settings import Config, config_from_dict, load_config, preset_names
from eventkubric.errors import ConfigError


def test_presets_load_with_paper_values():
    assert {"eventkubric", "preview", "smoke"} <= set(preset_names())
    paper = load_config("eventkubric")
    assert (paper.render.width, paper.render.height, paper.render.num_frames) == (512, 512, 96)
    assert paper.render.fps == 48.0
    assert paper.scene.static_objects == (10, 20) and paper.scene.dynamic_objects == (1, 3)
    assert paper.scene.camera.linear_probability == 0.6
    assert paper.tracks.num_tracks == 2048
    assert paper.events.contrast_pos == (0.16, 0.34) == paper.events.contrast_neg
    assert paper.upsample.interpolator == "exact"
    assert load_config("smoke").render.width < load_config("preview").render.width < 512


def test_overrides_are_typed_and_nested():
    cfg = load_config("smoke", overrides=["render.width=32", "scene.camera.focal_mm=50",
                                          "upsample.interpolator=linear", "events.contrast_pos=[0.2, 0.3]"])
    assert cfg.render.width == 32
    assert cfg.scene.camera.focal_mm == 50.0
    assert cfg.upsample.interpolator == "linear"
    assert cfg.events.contrast_pos == (0.2, 0.3)


def test_config_file_and_json_round_trip(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text("[render]\nwidth = 40\nheight = 30\n")
    cfg = load_config(config_file=path)
    assert (cfg.render.width, cfg.render.height, cfg.name) == (40, 30, "mine")
    assert config_from_dict(cfg.to_dict()) == cfg


@pytest.mark.parametrize("override, key, hint", [
    ("render.widht=3", "render.widht", "unknown key"),
    ("render.width=\"big\"", "render.width", "expected an integer"),
    ("render.denoise=1", "render.denoise", "true or false"),
    ("render.fps=0", "render.fps", "must be > 0"),
    ("render.fps=-48", "render.fps", "must be > 0"),
    ("render.width=0", "render.width", "must be > 0"),
    ("render.height=-5", "render.height", "must be > 0"),
    ("scene.static_objects=[5, 2]", "scene.static_objects", "min 5 > max 2"),
    ("events.contrast_pos=[0.3, 0.2]", "events.contrast_pos", "min 0.3 > max 0.2"),
    ("events.contrast_neg=[0.0, 0.2]", "events.contrast_neg", "must be > 0"),
    ("scene.object_scale=[1]", "scene.object_scale", "a list of 2"),
    ("upsample.interpolator=cubic", "upsample.interpolator", "one of 'exact', 'rife', 'flow', 'linear'; got 'cubic'"),
    ("upsample.rife_scale=3", "upsample.rife_scale", "one of 0.25, 0.5, 1.0, 2.0, 4.0; got 3.0"),
    ("scene.environment=studio", "scene.environment", "one of 'procedural', 'hdri'; got 'studio'"),
    ("scene.asset_sources=[\"nasa\"]", "scene.asset_sources", "unknown source"),
    ("render.previews=true", "render.previews", "unknown key"),  # removed: only `eventkubric render` writes PNGs
    ("upsample.threads=0", "upsample.threads", "must be > 0"),
])
def test_bad_values_name_the_key(override, key, hint):
    with pytest.raises(ConfigError) as info:
        load_config("smoke", overrides=[override])
    message = str(info.value)
    assert f"'{key}'" in message and hint in message
    assert "\n" not in message


def test_zero_objects_rejected():
    with pytest.raises(ConfigError, match="zero objects"):
        load_config("smoke", overrides=["scene.static_objects=[0, 0]", "scene.dynamic_objects=[0, 0]"])


def test_unknown_preset_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(ConfigError, match="unknown preset 'nope'"):
        load_config("nope")
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(config_file=tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[render\nwidth=")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(config_file=bad)
    with pytest.raises(ConfigError, match="not of the form"):
        load_config("smoke", overrides=["render.width"])


def test_defaults_are_valid():
    Config().check()


def test_cli_reports_config_error_in_one_line_with_status_2(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "eventkubric", "render", "--preset", "smoke",
                           "--set", "render.fps=0", "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "render.fps" in lines[0]
    assert not out.exists()


def test_the_presets_and_the_asset_catalog_are_the_files_at_the_repository_root():
    """pipelines/ and assets/ beside eventkubric/ are what a user reads and edits, and what runs."""
    from pathlib import Path

    from eventkubric.config.settings import PRESETS
    from eventkubric.scene.catalog import CATALOG

    root = Path(__file__).resolve().parents[2]
    names = sorted(p.stem for p in (root / "pipelines").glob("*.toml") if not p.stem.startswith("train_"))
    assert names == preset_names()
    for name in names:
        assert Path(PRESETS / f"{name}.toml").samefile(root / "pipelines" / f"{name}.toml")
    assert Path(CATALOG).samefile(root / "assets" / "catalog.toml")
