"""A SHA-256 digest of a checkpoint's contents: ``torch.load`` checks nothing, and a
damaged tensor would otherwise resume a run silently from different numbers."""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np
import torch


def _update(h, obj: Any) -> None:
    if isinstance(obj, dict):
        h.update(b"{")
        for key in sorted(obj, key=str):
            h.update(repr(key).encode())
            _update(h, obj[key])
        h.update(b"}")
    elif isinstance(obj, (list, tuple)):
        h.update(b"[")
        for item in obj:
            _update(h, item)
        h.update(b"]")
    elif isinstance(obj, torch.Tensor):
        t = obj.detach().cpu()
        h.update(f"tensor{t.dtype}{tuple(t.shape)}".encode())
        if t.dtype == torch.bfloat16:  # no numpy dtype: its 2-byte pattern
            t = t.view(torch.int16)
        h.update(t.numpy().tobytes())
    elif isinstance(obj, np.ndarray):
        h.update(f"array{obj.dtype.str}{obj.shape}".encode())
        h.update(np.ascontiguousarray(obj).tobytes())
    else:
        h.update(f"{type(obj).__name__}:{obj!r}".encode())


def state_digest(state: dict) -> str:
    """SHA-256 (hex) of a nested state (dicts in key order, lists, tensors with dtype and
    shape, arrays, scalars and strings by their repr)."""
    h = hashlib.sha256()
    _update(h, state)
    return h.hexdigest()
