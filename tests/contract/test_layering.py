"""The contract is the floor: it imports only `errors` of eventkubric and no heavy library, and the stages
and the loader reach the sample file through it, never through the dataset tools above them."""

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "eventkubric"


def imported_modules(folder: Path) -> dict[str, set[str]]:
    found = {}
    for path in folder.rglob("*.py"):
        names = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                names.add(node.module)
            elif isinstance(node, ast.Import):
                names.update(alias.name for alias in node.names)
        found[str(path.relative_to(PACKAGE))] = names
    return found


def test_the_contract_imports_only_errors_and_no_heavy_library():
    code = ("import sys, pkgutil, importlib, eventkubric.contract as c\n"
            "[importlib.import_module(f'eventkubric.contract.{m.name}') for m in pkgutil.iter_modules(c.__path__)]\n"
            "print(' '.join(sorted(sys.modules)))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    ours = {m for m in loaded if m.startswith("eventkubric.") and not m.startswith("eventkubric.contract")}
    assert ours == {"eventkubric.errors"}
    assert not {m.split(".")[0] for m in loaded} & {"torch", "bpy", "pybullet", "trimesh"}


def test_stages_and_loader_do_not_import_the_dataset_tools():
    for stage in ("scene", "render", "upsample", "events", "tracks", "data"):
        for path, names in imported_modules(PACKAGE / stage).items():
            assert not [n for n in names if n.startswith("eventkubric.dataset")], path
