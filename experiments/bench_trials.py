"""One bench trial as plain data: its spec, the function that runs it, its row.

The bench (:mod:`tendtree.experiments.bench`) runs its trials through the engine
(:mod:`tendtree.experiments.engine`). The job's context carries every teaching method's skill as
data (:func:`tendtree.skills.taught_skill.to_data`) and the skill directories (named by the
episode logs); a spec carries the trial's identity (teaching, insertion, group, index, label),
its cell (the validated configuration's fields) and the episode budget. :class:`BenchTrials`
validates both again where the trial runs and returns the :class:`~tendtree.experiments.
tend_sim.TrialResult` as a row, which :func:`result_of` turns back into the same result (NaN
travels as None, like in every JSON file tendtree writes).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from tendtree.behaviours.insertion_leaves import policy_options
from tendtree.experiments.engine import Row, Spec
from tendtree.experiments.table2 import LOADED_SKILL
from tendtree.experiments.tend_sim import TrialResult, tend_in_sim
from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig
from tendtree.sim.oracle import oracle_skill
from tendtree.skills import taught_skill
from tendtree.skills.config_io import to_dict
from tendtree.skills.errors import ConfigError
from tendtree.skills.jsonio import json_native
from tendtree.skills.taught_skill import TaughtSkill

if TYPE_CHECKING:
    from tendtree.experiments.bench import ObserverFactory


@dataclass(frozen=True)
class Task:
    """One trial to run: which leaf, which group, which index, in which cell, with the skill
    of which teaching method; ``label`` names the trial (``spiral-uncertainty-007``).

    A trial of a cell population (:mod:`tendtree.experiments.population_bench`) names the
    drawn cell it belongs to (``cell_index``) and, for the oracle skill, the cell that skill is
    built from (``skill_cell``: the trial then needs no skill of its teaching method).
    ``policy`` is the RRRL leaf's checkpoint ("" for the shipped policy)."""

    insertion: str
    group: str
    index: int
    cell: CellConfig
    timeout_s: float
    teaching: str = LOADED_SKILL
    label: str = ""
    skill_cell: CellConfig | None = None
    cell_index: int = -1
    policy: str = ""

    @property
    def namespace(self) -> str:
        return f"/bench/{self.teaching}/{self.insertion}/{self.group}/{self.index}"


#: How the reason of a trial that ended in an error begins.
ERROR_REASON = "trial error: "

#: The float fields of a TrialResult (None in a row stands for NaN).
_FLOATS = (
    "seated_depth_m",
    "max_holder_force_n",
    "max_wrist_force_n",
    "insert_time_s",
    "episode_time_s",
)


def task_spec(task: Task) -> dict[str, Any]:
    """The spec of a bench task (plain data; ``key`` is the task's label)."""
    return {
        "key": task.label or task.namespace,
        "teaching": task.teaching,
        "insertion": task.insertion,
        "group": task.group,
        "index": task.index,
        "timeout_s": task.timeout_s,
        "cell": json_native(to_dict(task.cell)),
        "skill_cell": None if task.skill_cell is None else json_native(to_dict(task.skill_cell)),
        "cell_index": task.cell_index,
        "policy": task.policy,
    }


def task_of(spec: Spec) -> Task:
    """The Task a spec describes, its cell validated again.

    Raises:
        ConfigError: a malformed spec or an invalid cell.
    """
    try:
        skill_cell = spec["skill_cell"]
        return Task(
            str(spec["insertion"]),
            str(spec["group"]),
            int(spec["index"]),
            CellConfig.from_dict(dict(spec["cell"])),
            float(spec["timeout_s"]),
            str(spec["teaching"]),
            str(spec["key"]),
            skill_cell=None if skill_cell is None else CellConfig.from_dict(dict(skill_cell)),
            cell_index=int(spec["cell_index"]),
            policy=str(spec["policy"]),
        )
    except (KeyError, TypeError) as e:
        raise ConfigError(f"bench trial spec {spec.get('key')!r}: missing or bad {e}") from None


def bench_context(
    skills: Mapping[str, TaughtSkill], skill_dirs: Mapping[str, str]
) -> dict[str, Any]:
    """The context of a bench job: every skill as data, and the directories it came from."""
    return {
        "skills": {k: taught_skill.to_data(s) for k, s in skills.items()},
        "skill_dirs": dict(skill_dirs),
    }


@dataclass(frozen=True)
class Prepared:
    """A bench context once validated in a worker."""

    skills: dict[str, TaughtSkill]
    skill_dirs: dict[str, str]


#: Per process: the oracle skills of the population cells seen so far (by cell).
_ORACLE_SKILLS: dict[CellConfig, TaughtSkill] = {}


def _task_skill(task: Task, prepared: Prepared) -> TaughtSkill:
    """The job's skill of the task's teaching method, or the oracle skill of its
    ``skill_cell`` (built once per cell and process)."""
    if task.skill_cell is None:
        skill = prepared.skills.get(task.teaching)
        if skill is None:
            raise ConfigError(f"trial {task.label!r}: no {task.teaching!r} skill in the job")
        return skill
    skill = _ORACLE_SKILLS.get(task.skill_cell)
    if skill is None:
        if len(_ORACLE_SKILLS) > 64:
            _ORACLE_SKILLS.clear()
        skill = _ORACLE_SKILLS[task.skill_cell] = oracle_skill(SimCell(task.skill_cell))
    return skill


@dataclass(frozen=True)
class BenchTrials:
    """The bench's trial function (:class:`tendtree.experiments.engine.TrialFunction`);
    ``observe`` gives every trial an observer (the episode logs of ``--log``)."""

    observe: ObserverFactory | None = None

    def prepare(self, context: Mapping[str, Any]) -> Prepared:
        skills = {k: taught_skill.from_data(v) for k, v in context["skills"].items()}
        return Prepared(skills, dict(context.get("skill_dirs", {})))

    def __call__(self, prepared: Prepared, spec: Spec) -> Row:
        task = task_of(spec)
        skill = _task_skill(task, prepared)

        def tend(post_tick: Any = ()) -> TrialResult:
            return tend_in_sim(
                skill,
                task.cell,
                task.insertion,
                namespace=task.namespace,
                timeout_s=task.timeout_s,
                post_tick=post_tick,
                **policy_options(task.insertion, task.policy),
            )

        if self.observe is None:
            res = tend()
        else:
            with self.observe(task, prepared.skill_dirs.get(task.teaching, "")) as obs:
                res = tend([obs.on_tick])
                obs.close(res, res.summary())
        return {"key": spec["key"], "result": result_row(res)}


def result_row(res: TrialResult) -> dict[str, Any]:
    """A TrialResult as plain data (the force curve included)."""
    d = json_native(res.summary())
    d["force_t"] = json_native(res.force_t)
    d["force_n"] = json_native(res.force_n)
    return d


def _num(v: Any) -> float:
    return math.nan if v is None else float(v)


def result_of(row: Row, task: Task) -> TrialResult:
    """The TrialResult of a bench row; an error row (``error``) becomes a failed trial of
    ``task`` whose reason is the error and whose measured figures are NaN."""
    if "error" in row:
        nan = math.nan
        off = task.cell.base_error.offset_mm
        return TrialResult(
            success=False,
            seated_depth_m=nan,
            released=False,
            tree_success=False,
            reason=f"{ERROR_REASON}{row['error']}",
            insertion=task.insertion,
            max_holder_force_n=nan,
            max_wrist_force_n=nan,
            insert_time_s=nan,
            episode_time_s=nan,
            guard_tripped="",
            offset_mm=(float(off[0]), float(off[1])),
            seed=int(task.cell.seed),
        )
    d = dict(row["result"])
    for k in _FLOATS:
        d[k] = _num(d[k])
    d["offset_mm"] = (_num(d["offset_mm"][0]), _num(d["offset_mm"][1]))
    d["replay"] = {k: _num(v) for k, v in d["replay"].items()}
    d["force_t"] = np.asarray([_num(v) for v in d["force_t"]], dtype=float)
    d["force_n"] = np.asarray([_num(v) for v in d["force_n"]], dtype=float)
    return TrialResult(**d)
