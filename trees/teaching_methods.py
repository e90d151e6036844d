"""The three teaching methods of the paper's comparison, by name, in the simulated cell.

``TEACHING_METHODS[name](cell_cfg, seed, out_dir=None) -> TeachResult``:

- ``"ibvs"``: the paper's method, :func:`tendtree.trees.teach_sim.teach_in_sim` (the person
  carries the part, the robot follows by IBVS; contact-free).
- ``"pendant"``: teach-pendant jogging, :class:`~tendtree.behaviours.pendant_teach.PendantTeach`
  driven by :class:`~tendtree.sim.operators.SimPendantOperator`.
- ``"hand-guiding"``: freedrive, :class:`~tendtree.behaviours.hand_guide_teach.HandGuideTeach`
  driven by :class:`~tendtree.sim.operators.SimHandGuideOperator`.

The baselines run the teaching tree with other leaves (:func:`guided_teaching_tree`): the robot
itself carries the part, so it picks it first, and RF2 is taken after the release at the pose
that corresponds to the DVSP over the DFP (the cup covers the marker while it holds the part)::

    Teach (Sequence, memory)
    ├── Define grasp pose (DGP)            the user shows the grasp
    ├── Move up to DVSP                     writes base_T_dvsp
    ├── Capture RF1                         (marker on the part at the pick place)
    ├── Approach DGP
    ├── Pick                                seal and lift
    ├── Guide and record (Parallel)         succeeds with its first child
    │   ├── <guide leaf>                    ← swappable: PendantTeach, HandGuideTeach, ...
    │   └── Record trajectory               the TCP path is the part's path
    ├── Release
    ├── Move up to the RF2 pose             DFP · Trans(0, 0, −dvsp_lift)
    ├── Capture RF2
    └── Save taught skill                   metadata teaching_method

``seed`` seeds the cell (``cell_cfg.replace(seed=seed)``: sensor noise, the grasp definition's
human error, the demonstrator) and the simulated person. Each run gets its own blackboard
namespace, unset afterwards. Ground-truth metrics are those of ``teach_in_sim`` plus, for every
method alike, ``dfp_error_mm``/``dfp_error_deg`` against the pose that seats the part as grasped
at the DGP (``seated_part_pose · inv(part_at_pick) · DGP``) and its components
``dfp_offset_xyz_mm`` (base axes; z < 0: the recorded pose is too deep, the cup was pressed).
"""

from __future__ import annotations

import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import py_trees

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE
from tendtree.behaviours.capture_reference import CaptureReference
from tendtree.behaviours.hand_guide_teach import HandGuideTeach
from tendtree.behaviours.move_to_pose import MoveToPose
from tendtree.behaviours.operator_request import DefineGrasp
from tendtree.behaviours.pendant_teach import PendantTeach
from tendtree.behaviours.pick import Pick, PickConfig
from tendtree.behaviours.release import Release
from tendtree.behaviours.save_skill import SaveTaughtSkill
from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig
from tendtree.sim.operators import SimHandGuideOperator, SimPendantOperator
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.errors import ConfigError
from tendtree.skills.operator_models import HandGuideOperatorConfig, PendantOperatorConfig
from tendtree.skills.transforms import inv_T, pose_error
from tendtree.trees.runner import run_tree
from tendtree.trees.teach_sim import TeachResult, cell_summary, teach_in_sim
from tendtree.trees.teaching import MarkerSpec, marker_of_cell, move_and_record, skill_metadata

#: The person's seed is derived from the run's seed (the cell uses ``seed`` itself).
_PERSON_SEED_OFFSET = 104729


@dataclass(frozen=True)
class GuidedTeachingConfig:
    """Parameters of :func:`guided_teaching_tree`.

    Attributes:
        dvsp_lift_m: the DVSP is this far back along the tool from the DGP; RF2 is taken as far
            back from the DFP [m].
        pick: the pick before the guidance (``pick.standoff_m``: approach height above the DGP).
    """

    dvsp_lift_m: float = 0.06
    pick: PickConfig = field(default_factory=PickConfig)

    def __post_init__(self) -> None:
        if not 0.02 <= self.dvsp_lift_m <= 0.3:
            raise ConfigError(f"dvsp_lift_m must be in [0.02, 0.3] m, got {self.dvsp_lift_m!r}")


def guided_teaching_tree(
    marker: MarkerSpec,
    guide: py_trees.behaviour.Behaviour,
    *,
    method: str,
    config: GuidedTeachingConfig | None = None,
    out_dir: str | Path | None = None,
    metadata: dict[str, Any] | None = None,
    namespace: str = DEFAULT_NAMESPACE,
) -> py_trees.behaviour.Behaviour:
    """The teaching tree for methods where the robot carries the part (module docstring).

    Args:
        marker: the marker on the part (RF1, RF2).
        guide: the leaf that moves the held part to its final place and writes BASE_T_DFP and
            CAM_T_OBJ (built with the same ``namespace``).
        method: the ``teaching_method`` recorded in the skill's metadata.
        config: tree parameters.
        out_dir: save the taught skill there (atomically).
        metadata: extra metadata (``cell``, ...).
        namespace: the episode's blackboard namespace.
    """
    cfg = config or GuidedTeachingConfig()
    ns = namespace
    meta = skill_metadata(method, metadata)
    side, mid = marker.side_m, marker.marker_id
    guide_and_record = move_and_record("Guide and record", guide, ns)
    return py_trees.composites.Sequence(
        name="Teach",
        memory=True,
        children=[
            DefineGrasp(namespace=ns),
            MoveToPose(
                keys.BASE_T_DGP,
                tool_offset=(0.0, 0.0, -cfg.dvsp_lift_m),
                write_key=keys.BASE_T_DVSP,
                name="Move up to DVSP",
                namespace=ns,
            ),
            CaptureReference("rf1", marker_id=mid, marker_side_m=side, namespace=ns),
            MoveToPose(
                keys.BASE_T_DGP,
                tool_offset=(0.0, 0.0, -cfg.pick.standoff_m),
                name="Approach DGP",
                namespace=ns,
            ),
            Pick(cfg.pick, namespace=ns),
            guide_and_record,
            Release(namespace=ns),
            MoveToPose(
                keys.BASE_T_DFP,
                tool_offset=(0.0, 0.0, -cfg.dvsp_lift_m),
                name="Move up to the RF2 pose",
                namespace=ns,
            ),
            CaptureReference("rf2", marker_id=mid, marker_side_m=side, namespace=ns),
            SaveTaughtSkill(
                marker_id=mid, marker_side_m=side, metadata=meta, out_dir=out_dir, namespace=ns
            ),
        ],
    )


class _SimPerson(Protocol):
    def step(self) -> None: ...


def _unset_namespace(namespace: str) -> None:
    storage = py_trees.blackboard.Blackboard.storage
    prefix = namespace.rstrip("/") + "/"
    for k in [k for k in storage if k.startswith(prefix)]:
        del storage[k]


def seated_dfp_metrics(skill: Any, cell: SimCell, part_at_pick: np.ndarray) -> dict[str, Any]:
    """The DFP's error against the TCP pose that seats the part as grasped at the DGP [mm, deg]
    (ground truth; the same for every method)."""
    true_dfp = cell.seated_part_pose() @ inv_T(part_at_pick) @ skill.base_T_dgp
    dp, da = pose_error(skill.base_T_dfp, true_dfp)
    return {
        "dfp_error_mm": dp * 1e3,
        "dfp_error_deg": float(np.degrees(da)),
        "dfp_offset_xyz_mm": ((skill.base_T_dfp[:3, 3] - true_dfp[:3, 3]) * 1e3).tolist(),
    }


def teach_guided(
    cell_cfg: CellConfig,
    method: str,
    make_leaf: Callable[[str], py_trees.behaviour.Behaviour],
    make_person: Callable[[SimCell, int], Any],
    *,
    seed: int,
    out_dir: str | Path | None = None,
    config: GuidedTeachingConfig | None = None,
    timeout_s: float = 900.0,
) -> TeachResult:
    """Teach with a guide leaf and a simulated person in a fresh cell; measure by ground truth.

    Args:
        cell_cfg: the cell (its seed is replaced by ``seed``).
        method: the method's name (metadata, namespace).
        make_leaf: builds the guide leaf for a namespace.
        make_person: builds the simulated person for the cell and a seed; it implements the
            Operator protocol and ``step()`` (called after every tick).
        seed: seeds the cell and the person.
        out_dir: save the skill there.
        config: tree parameters.
        timeout_s: robot-clock budget [s].
    """
    cfg_run = cell_cfg.replace(seed=int(seed))
    cell = SimCell(cfg_run)
    robot = SimRobot(cell)
    person = make_person(cell, int(seed) + _PERSON_SEED_OFFSET)
    ns = f"/teach_{method.replace('-', '_')}_{uuid.uuid4().hex[:8]}"
    guide = make_leaf(ns)
    root = guided_teaching_tree(
        marker_of_cell(cfg_run),
        guide,
        method=method,
        config=config,
        out_dir=out_dir,
        metadata={"cell": cell_summary(cfg_run)},
        namespace=ns,
    )
    part_at_pick = cell.part_pose()
    track = {"guiding": False, "robot_contact_max": 0.0, "wrist_max": 0.0, "holder_max": 0.0}
    curve: list[tuple[float, float]] = []

    def tick(_tree: py_trees.trees.BehaviourTree, r: SimRobot) -> None:
        person.step()
        guiding = guide.status == py_trees.common.Status.RUNNING
        if guiding:
            # during the guidance only: the pick's own press on the part is not teaching contact
            track["robot_contact_max"] = max(track["robot_contact_max"], cell.robot_contact_force())
            track["wrist_max"] = max(track["wrist_max"], float(np.linalg.norm(r.wrench()[:3])))
            track["holder_max"] = max(track["holder_max"], cell.holder_force())
            if int(round(r.time / r.period)) % 10 == 0:
                curve.append((r.time, cell.holder_force()))

    robot.zero_ft()
    cell.max_holder_force = 0.0
    try:
        run = run_tree(
            root,
            robot,
            timeout_s=timeout_s,
            namespace=ns,
            setup_kwargs={"operator": person},
            on_tick=tick,
        )
    finally:
        _unset_namespace(ns)
        robot.close()
    skill = run.blackboard.get(keys.TAUGHT_SKILL) if run.success else None
    log = getattr(person, "log", None)
    metrics: dict[str, Any] = {
        "method": method,
        "seed": int(seed),
        "success": run.success,
        "reason": run.reason,
        "run_time_s": run.duration_s,
        "max_wrist_reading_n": track["wrist_max"],
        "max_robot_contact_force_n": track["robot_contact_max"],
        "max_holder_force_n": cell.max_holder_force,
        "max_holder_force_guiding_n": track["holder_max"],
        "max_contact_force_n": max(track["robot_contact_max"], cell.max_holder_force),
        "attempts": None if log is None else log.attempts,
        "presses": None if log is None else log.presses,
        "gave_up": None if log is None else log.gave_up,
        "holder_force_curve": curve,
    }
    if hasattr(person, "max_hand_force_n"):
        metrics["max_hand_force_n"] = float(person.max_hand_force_n)
    if skill is not None:
        traj = skill.trajectory
        kin = robot.kinematics
        metrics |= {
            # the paper: "the time costed by the user to move the robot from the DGP to the DFP"
            "teach_time_s": float(traj.t[-1] - traj.t[0]),
            "demonstration_s": float(traj.t[-1] - traj.t[0]),
            "samples": int(len(traj.t)),
            "within_limits": bool(all(kin.within_limits(q) for q in traj.q)),
            "collision_free": bool(all(not kin.in_collision(q) for q in traj.q[::50])),
        } | seated_dfp_metrics(skill, cell, part_at_pick)
        if run.blackboard.get(keys.SKILL_DIR):
            metrics["skill_dir"] = run.blackboard[keys.SKILL_DIR]
    return TeachResult(run, skill, metrics)


def teach_pendant(
    cell_cfg: CellConfig,
    seed: int,
    out_dir: str | Path | None = None,
    *,
    person: PendantOperatorConfig | None = None,
) -> TeachResult:
    """Teach-pendant teaching in the simulated cell (``person``: the operator's model)."""
    return teach_guided(
        cell_cfg,
        "pendant",
        lambda ns: PendantTeach(namespace=ns),
        lambda cell, s: SimPendantOperator(cell, s, person),
        seed=seed,
        out_dir=out_dir,
    )


def teach_hand_guiding(
    cell_cfg: CellConfig,
    seed: int,
    out_dir: str | Path | None = None,
    *,
    person: HandGuideOperatorConfig | None = None,
) -> TeachResult:
    """Hand-guiding (freedrive) teaching in the simulated cell (``person``: the operator's
    model, e.g. a harder ``push_force_n``)."""
    return teach_guided(
        cell_cfg,
        "hand-guiding",
        lambda ns: HandGuideTeach(namespace=ns),
        lambda cell, s: SimHandGuideOperator(cell, s, person),
        seed=seed,
        out_dir=out_dir,
    )


def teach_ibvs(cell_cfg: CellConfig, seed: int, out_dir: str | Path | None = None) -> TeachResult:
    """The paper's IBVS teaching (``teach_in_sim``), with the same seated-pose DFP metrics."""
    cfg_run = cell_cfg.replace(seed=int(seed))
    robot = SimRobot(SimCell(cfg_run))
    part_at_pick = robot.cell.part_pose()
    ns = f"/teach_ibvs_{uuid.uuid4().hex[:8]}"
    try:
        res = teach_in_sim(cfg_run, out_dir=out_dir, robot=robot, namespace=ns)
    finally:
        _unset_namespace(ns)
        robot.close()
    res.metrics |= {"method": "ibvs", "seed": int(seed)}
    if res.skill is not None:
        # teach_in_sim's own error is against the part where the hand left it; keep it apart
        res.metrics["dfp_error_vs_part_mm"] = res.metrics["dfp_error_mm"]
        res.metrics |= seated_dfp_metrics(res.skill, robot.cell, part_at_pick)
    return res


class TeachFn(Protocol):
    def __call__(
        self, cell_cfg: CellConfig, seed: int, out_dir: str | Path | None = None
    ) -> TeachResult: ...


#: Teaching methods by name: ``TEACHING_METHODS[name](cell_cfg, seed, out_dir=None)``.
TEACHING_METHODS: dict[str, TeachFn] = {
    "ibvs": teach_ibvs,
    "pendant": teach_pendant,
    "hand-guiding": teach_hand_guiding,
}


def teach(
    name: str, cell_cfg: CellConfig, seed: int, out_dir: str | Path | None = None
) -> TeachResult:
    """Teach with the method ``name``; a ConfigError names the valid ones."""
    try:
        fn = TEACHING_METHODS[name]
    except KeyError:
        raise ConfigError(
            f"unknown teaching method {name!r}; valid: {', '.join(TEACHING_METHODS)}"
        ) from None
    return fn(cell_cfg, seed, out_dir)
