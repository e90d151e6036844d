"""JSON-native summaries of blackboard values, as the episode log records them."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from tendtree.skills.jsonio import json_native

#: Arrays with at most this many elements are logged in full.
FULL_ARRAY_MAX = 16
_STR_MAX = 300


def _num(x: float) -> float | None:
    number: float | None = json_native(float(x))  # NaN and inf are null in JSON
    return number


def summarise(value: Any, depth: int = 0) -> Any:
    """A JSON-native summary of a blackboard value: scalars and short strings as they are, small
    arrays in full, large arrays by shape and range, containers and dataclasses shallowly."""
    if value is None or isinstance(value, bool):
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return _num(float(value))
    if isinstance(value, str):
        return value if len(value) <= _STR_MAX else value[:_STR_MAX] + "…"
    if isinstance(value, np.ndarray):
        if value.size <= FULL_ARRAY_MAX and value.dtype.kind in "biuf":
            return (
                [summarise(v) for v in value.tolist()]
                if value.ndim == 1
                else {"array": list(value.shape), "values": _plain_list(value)}
            )
        d: dict[str, Any] = {"array": list(value.shape), "dtype": str(value.dtype)}
        if value.dtype.kind in "biuf" and value.size:
            d["min"], d["max"] = _num(float(np.min(value))), _num(float(np.max(value)))
        return d
    if depth >= 2:
        return {"type": type(value).__name__}
    if isinstance(value, (list, tuple)):
        if len(value) <= 8:
            return [summarise(v, depth + 1) for v in value]
        return {"list": len(value), "last": summarise(value[-1], depth + 1)}
    if isinstance(value, dict):
        items = list(value.items())
        out = {str(k): summarise(v, depth + 1) for k, v in items[:24]}
        if len(items) > 24:
            out["…"] = f"{len(items) - 24} more"
        return out
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            "type": type(value).__name__,
            "fields": {
                f.name: summarise(getattr(value, f.name), depth + 1)
                for f in dataclasses.fields(value)
            },
        }
    if hasattr(value, "value") and type(value).__module__ == "py_trees.common":
        return str(value.value)
    return {"type": type(value).__name__, "repr": repr(value)[:120]}


def _plain_list(a: np.ndarray) -> Any:
    return (
        [[_num(float(x)) for x in row] for row in a.reshape(a.shape[0], -1).tolist()]
        if a.ndim > 1
        else [_num(float(x)) for x in a.tolist()]
    )


def dumps_record(record: dict[str, Any]) -> str:
    """One record as a compact JSON line (NaN refused: records are made JSON-native first)."""
    return json.dumps(record, separators=(",", ":"), allow_nan=False, default=_json_default)


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, np.ndarray):
        return summarise(o)
    if isinstance(o, Path):
        return str(o)
    return repr(o)
