"""Checkpoints that resume exactly: weights, optimiser, schedule, position in the data and RNG states.

Every checkpoint is read with `torch.load(weights_only=True)`: only tensors and plain Python types
(dict, list, tuple, str, numbers, None) are accepted, so a file from elsewhere cannot run code when it
is opened. RNG states are therefore stored as plain tensors and numbers, not as the library objects.
"""

from __future__ import annotations

import pickle
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

from eventkubric.atomic import atomic_path
from eventkubric.errors import InputError

FORMAT = 1


def rng_state() -> dict[str, Any]:
    """Python, numpy, torch (and CUDA) generator states as tensors and plain numbers."""
    version, words, gauss = random.getstate()
    kind, keys, position, has_gauss, cached = np.random.get_state()
    state = {"python": {"version": version, "words": torch.tensor(words, dtype=torch.int64), "gauss": gauss},
             "numpy": {"kind": str(kind), "keys": torch.from_numpy(keys.astype(np.int64)),
                       "position": int(position), "has_gauss": int(has_gauss), "cached": float(cached)},
             "torch": torch.get_rng_state()}
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def restore_rng(state: dict[str, Any]) -> None:
    python, numpy_state = state["python"], state["numpy"]
    random.setstate((python["version"], tuple(python["words"].tolist()), python["gauss"]))
    np.random.set_state((numpy_state["kind"], numpy_state["keys"].numpy().astype(np.uint32),
                         numpy_state["position"], numpy_state["has_gauss"], numpy_state["cached"]))
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def save_checkpoint(path: Path, payload: dict[str, Any]) -> None:
    """Write to a temporary name, then rename: a crash never leaves a truncated checkpoint behind."""
    with atomic_path(path) as tmp:
        torch.save({"format": FORMAT, **payload}, tmp)


def load_weights_only(path: str | Path) -> Any:
    """`torch.load` that accepts tensors and plain types only; anything else is refused, never run."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"checkpoint '{path}' does not exist; pass RUN/checkpoints/last.pt of a training run")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        if "Unsupported global" in str(exc):  # a reference to a function or class: code to run
            raise InputError(f"checkpoint '{path}' refused: it holds Python objects other than tensors and "
                             "plain types, and loading those could run code; use a checkpoint written by "
                             "eventkubric train or a plain state dict") from None
        raise InputError(f"checkpoint '{path}' cannot be read (UnpicklingError); it is truncated or "
                         "not a torch checkpoint") from None
    except Exception as exc:  # torch raises several types for truncated or foreign files
        raise InputError(f"checkpoint '{path}' cannot be read ({type(exc).__name__}); it is truncated or "
                         "not a torch checkpoint") from None


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a checkpoint written by `save_checkpoint` (safely: see the module docstring)."""
    return checked_checkpoint(load_weights_only(path), path)


def checked_checkpoint(payload: Any, path: str | Path) -> dict[str, Any]:
    """`payload` if it is an eventkubric tracker checkpoint, else a one-line InputError."""
    if not isinstance(payload, dict) or payload.get("format") != FORMAT or "model" not in payload:
        raise InputError(f"checkpoint '{path}' is not an eventkubric tracker checkpoint (format {FORMAT})")
    return payload
