"""Checkpoint files: plain tensors and JSON strings, written with `torch.save` and read back with
`torch.load(weights_only=True)` (no arbitrary object is ever unpickled), with a SHA-256 content hash
over a header string and the tensors, which loading recomputes (a damaged file is caught; later files,
e.g. plan graphs, name the model they were made with by this hash). Every trained network of the project
(the diffusion planner, the cube controller) is stored this way.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Iterable

import torch

from cmctd.errors import UserError


def content_hash(header: str, groups: Iterable[dict[str, torch.Tensor]]) -> str:
    """SHA-256 of `header` and every tensor of `groups` (each group's keys in sorted order)."""
    h = hashlib.sha256()
    h.update(header.encode())
    for group in groups:
        for k in sorted(group):
            h.update(k.encode())
            h.update(group[k].detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


def write_payload(path: Path, payload: dict) -> None:
    """Write `payload` (tensors, strings, numbers, dicts of them) to `path` atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)


def read_payload(path: Path, missing: str) -> dict:
    """The payload of `path` (tensors only, `weights_only`); `missing` says what to do when there is no
    such file. A file torch cannot read is one `UserError`."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"checkpoint {path} does not exist; {missing}")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # any damage: truncated zip, foreign pickle
        raise UserError(f"cannot read checkpoint {path} ({type(e).__name__}); it is damaged or not a "
                        f"cmctd checkpoint") from None
