"""The dataset folder on disk: every file and folder name, sample names, and the one split-file reader.

A dataset root holds `samples/sample_XXXXXX.h5` (six digits), `splits/{train,val,test}.txt`,
`dataset.json`, the logs, and while a run is going `work/`, `failed/` and `damaged/`. The generator,
`validate`, the exports and the loader all take these names from here, so a split file means the same
to every reader.

A split-file line is a sample index (`3`), a file stem (`sample_000003`) or a file name
(`sample_000003.h5`, with or without a folder such as `samples/`); blank lines and text after `#` are
ignored. The generator writes file names, one a line.
"""

from __future__ import annotations

import re
from pathlib import Path

from eventkubric.errors import DatasetError, SampleError

SAMPLES_DIR = "samples"
WORK_DIR = "work"
FAILED_DIR = "failed"
DAMAGED_DIR = "damaged"  # samples that failed validation, moved aside by `validate --repair`
SPLITS_DIR = "splits"
SPLITS = ("train", "val", "test")
MANIFEST = "dataset.json"
LOG_FILE = "gen.log"
STAGE_LOG = "stages.log"  # what the stages themselves print (Blender, warnings)
PROGRESS_FILE = "progress.json"  # in a sample's work folder while it is made: stage, step, time left
SUFFIX = ".h5"
_SPLIT_LINE = re.compile(r"^(?:sample_)?(\d+)(?:\.h5)?$")


MAX_SAMPLES = 1_000_000  # sample names have six digits, so a listing sorts by name as by index


def sample_name(index: int) -> str:
    return f"sample_{index:06d}"


def sample_index(name: str) -> int:
    """Index of `sample_XXXXXX[.h5]`; SampleError for any other name."""
    stem = Path(name).name.removesuffix(SUFFIX)
    digits = stem.removeprefix("sample_")
    if not stem.startswith("sample_") or not digits.isdigit():
        raise SampleError(f"'{name}' is not a sample name of the form sample_XXXXXX.h5")
    return int(digits)


def sample_path(root: str | Path, index: int) -> Path:
    return Path(root) / SAMPLES_DIR / f"{sample_name(index)}{SUFFIX}"


def failure_path(root: str | Path, index: int) -> Path:
    """Where gen records why sample `index` failed after its retries."""
    return Path(root) / FAILED_DIR / f"{sample_name(index)}.json"


def list_samples(root: str | Path) -> dict[int, Path]:
    """Published sample files by index (temporary or foreign files are ignored)."""
    folder = Path(root) / SAMPLES_DIR
    found: dict[int, Path] = {}
    if folder.is_dir():
        for path in folder.glob(f"sample_*{SUFFIX}"):
            try:
                found[sample_index(path.name)] = path
            except SampleError:
                continue
    return dict(sorted(found.items()))


def split_path(root: str | Path, split: str) -> Path:
    return Path(root) / SPLITS_DIR / f"{split}.txt"


def split_text(indices: list[int]) -> str:
    """The content of a split file listing these samples, as the generator writes it."""
    return "".join(f"{sample_name(i)}{SUFFIX}\n" for i in indices)


def read_split(root: str | Path, split: str) -> list[tuple[int, Path]]:
    """(sample index, sample path) for every entry of the split file, in file order."""
    path = split_path(root, split)
    if not path.is_file():
        raise DatasetError(f"{path}: split file not found; is {root} an EventKubric dataset root "
                           f"(with {SAMPLES_DIR}/ and {SPLITS_DIR}/{{{','.join(SPLITS)}}}.txt)? "
                           f"Rerun eventkubric-gen on it to rebuild the split files")
    entries = []
    for number, raw in enumerate(path.read_text().splitlines(), start=1):
        text = raw.split("#", 1)[0].strip()
        if not text:
            continue
        match = _SPLIT_LINE.match(text.replace("\\", "/").rsplit("/", 1)[-1])
        if match is None:
            raise DatasetError(f"{path}:{number}: '{text}' is not a sample index (3) or name "
                               f"(sample_000003); fix or delete the line")
        index = int(match.group(1))
        entries.append((index, sample_path(root, index)))
    return entries
