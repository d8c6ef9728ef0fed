"""`eventkubric bench draws`: scenes through the scene and simulate stages, failures counted, not raised."""

import json

from eventkubric.bench.draws import survey
from eventkubric.cli import main


def test_the_survey_counts_draws_and_records_each_failure_with_its_index(tmp_path):
    log = tmp_path / "draws.jsonl"
    ok = survey("smoke", 3, log=log)
    assert ok["draws"] == 3 and ok["failures"] == 0 and ok["objects"] >= 9
    assert [json.loads(line)["index"] for line in log.read_text().splitlines()] == [0, 1, 2]
    exploding = survey("smoke", 2, overrides=("physics.max_speed=0.5",), first=5)
    assert exploding["failures"] == 2 and "physics exploded" in exploding["failed"]["5"]


def test_draws_only_for_bench_draws(capfd):
    assert main(["bench", "scene", "--draws", "3"]) == 2
    assert "--draws applies to 'eventkubric bench draws' only" in capfd.readouterr().err
