"""JSON for summaries and logs: one conversion of numpy values and non-finite floats, one
atomic writer.

JSON has no NaN or infinity; a figure that was not measured (an insertion that never started, a
mean over no trials) is NaN in Python and ``null`` in every JSON file tendtree writes.
"""

from __future__ import annotations

import errno
import json
import math
from pathlib import Path
from typing import Any

import numpy as np


def json_native(obj: Any) -> Any:
    """``obj`` with numpy arrays and scalars as Python lists and numbers, tuples as lists, dict
    keys as strings and NaN/inf as None, recursively; anything else as it is."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): json_native(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_native(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_native(obj.tolist())
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return json_native(obj.item())
    return obj


def write_json(path: str | Path | None, data: Any) -> None:
    """Write ``data`` (through :func:`json_native`) as indented JSON to ``path``, atomically
    (a temporary file renamed into place); nothing when ``path`` is None or empty."""
    if not path:
        return
    p = Path(path)
    if p.is_dir():
        raise IsADirectoryError(errno.EISDIR, "is a folder, not a file", str(p))
    text = json.dumps(json_native(data), indent=2, default=str) + "\n"
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(p.suffix + ".tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(p)
    except BaseException:
        tmp.unlink(missing_ok=True)  # never leave the temporary file behind
        raise
