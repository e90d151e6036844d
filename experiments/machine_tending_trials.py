"""One machine-tending episode as a trial of the engine (:mod:`tendtree.experiments.engine`):
its spec (the cell's fields, the seed, the insertion leaf), the function that runs it in a
worker (the cell validated again there, the stations' oracle skills built once per cell and
process) and its row, which :func:`result_of` turns back into the same
:class:`~tendtree.experiments.machine_tending.MachineTendingResult`."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from tendtree.experiments.engine import Row, Spec
from tendtree.experiments.machine_tending import MachineTendingResult, trial
from tendtree.sim.config import CellConfig
from tendtree.skills.config_io import to_dict
from tendtree.skills.jsonio import json_native

#: How the reason of an episode that ended in an error begins.
ERROR_REASON = "trial error: "


def episode_spec(cfg: CellConfig, seed: int, insertion: str) -> dict[str, Any]:
    """The spec of episode ``seed`` on ``cfg`` with ``insertion``."""
    return {
        "key": f"{insertion}-seed{seed:06d}",
        "seed": int(seed),
        "insertion": insertion,
        "cell": json_native(to_dict(cfg)),
    }


@dataclass(frozen=True)
class MachineTendingTrials:
    """The machine-tending bench's trial function."""

    def prepare(self, context: Mapping[str, Any]) -> None:
        return None

    def __call__(self, prepared: None, spec: Spec) -> Row:
        cfg = CellConfig.from_dict(dict(spec["cell"]))
        res = trial((cfg, int(spec["seed"]), str(spec["insertion"])))
        return {"key": spec["key"], "result": json_native(res.summary())}


def _num(v: Any) -> float:
    return math.nan if v is None else float(v)


def result_of(row: Row, spec: Spec) -> MachineTendingResult:
    """The result of a row; an error row is a failed episode whose reason is the error."""
    if "error" in row:
        return MachineTendingResult(
            success=False,
            steps={},
            truth={},
            tree_success=False,
            reason=f"{ERROR_REASON}{row['error']}",
            max_force_n={},
            offsets_mm={},
            episode_time_s=math.nan,
            seed=int(spec["seed"]),
        )
    d = dict(row["result"])
    return MachineTendingResult(
        success=bool(d["success"]),
        steps={k: bool(v) for k, v in d["steps"].items()},
        truth={k: str(v) for k, v in d["truth"].items()},
        tree_success=bool(d["tree_success"]),
        reason=str(d["reason"]),
        max_force_n={k: _num(v) for k, v in d["max_force_n"].items()},
        offsets_mm={k: (_num(v[0]), _num(v[1])) for k, v in d["offsets_mm"].items()},
        episode_time_s=_num(d["episode_time_s"]),
        seed=int(d["seed"]),
        recovered=[(str(a), str(b)) for a, b in d["recovered"]],
    )
