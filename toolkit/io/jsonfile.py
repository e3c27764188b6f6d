"""JSON output: plain-JSON values for NumPy scalars, arrays and percentages, written atomically."""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

from toolkit.io.atomic import atomic_path
from toolkit.params import Pct

__all__ = ["json_value", "write_json"]


def json_value(value: Any) -> Any:
    """``json.dump``'s ``default`` hook: NumPy values become Python ones, percentages their text."""
    if isinstance(value, Pct):
        return str(value)
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def write_json(path: str, data: Any, *, force: bool = True) -> None:
    """Write ``data`` as indented JSON atomically."""
    with atomic_path(path, force=force) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2, default=json_value)
            fh.flush()
            os.fsync(fh.fileno())
