"""Split files: `ROOT/splits/<split>.txt` lists the split's samples, one per line.

A line is a sample index (`3`), a file stem (`sample_000003`) or a file name (`sample_000003.h5`, with
or without a folder such as `samples/`); blank lines and text after `#` are ignored. Each names `ROOT/samples/sample_XXXXXX.h5` (six digits).
"""

from __future__ import annotations

import re
from pathlib import Path

from eventkubric.errors import DatasetError

LINE = re.compile(r"^(?:sample_)?(\d+)(?:\.h5)?$")


def sample_path(root: Path, index: int) -> Path:
    """Where the contract puts sample `index` under a dataset root."""
    return root / "samples" / f"sample_{index:06d}.h5"


def read_split(root: Path, split: str) -> list[tuple[int, Path]]:
    """(sample index, sample path) for every entry of the split file, in file order."""
    split_file = root / "splits" / f"{split}.txt"
    if not split_file.is_file():
        raise DatasetError(f"{split_file}: split file not found; is {root} an EventKubric dataset root "
                           f"(with samples/ and splits/{{train,val,test}}.txt)?")
    entries = []
    for number, raw in enumerate(split_file.read_text().splitlines(), start=1):
        text = raw.split("#", 1)[0].strip()
        if not text:
            continue
        match = LINE.match(text.replace("\\", "/").rsplit("/", 1)[-1])
        if match is None:
            raise DatasetError(f"{split_file}:{number}: '{text}' is not a sample index (3) or name "
                               f"(sample_000003); fix or delete the line")
        index = int(match.group(1))
        entries.append((index, sample_path(root, index)))
    return entries
