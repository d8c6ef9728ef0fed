"""The usage example of docs/data.md runs as written on a real (tiny) dataset root."""

import re
from pathlib import Path

import numpy as np

from eventkubric.bench.synthetic_samples import random_sample

DOC = Path(__file__).resolve().parents[2] / "docs" / "data.md"


def test_usage_example_runs(make_root, capsys):
    sample = random_sample(np.random.default_rng(0), 3000, 300, height=16, width=16, num_frames=25)
    root = make_root({0: sample, 1: sample}, (16, 16))
    code = re.search(r"```python\n(.*?)```", DOC.read_text(), re.S).group(1)
    exec(compile(code.replace("/path/to/EventKubric", str(root)), str(DOC), "exec"), {})
    printed = capsys.readouterr().out
    assert "torch.Size([2, 24, 10, 16, 16]) torch.Size([2, 24, 256, 2])" in printed
