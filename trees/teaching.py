"""The teaching tree (contribution C1): reference photo, IBVS following under constraints,
trajectory recording, and the desired final pose.

    Teach (Sequence, memory)
    ├── Define grasp pose (DGP)              the user shows the grasp
    ├── Move to DGP                           (2 mm stand-off: teaching touches nothing)
    ├── Move up to DVSP                       writes base_T_dvsp
    ├── Capture RF1                           + relative pose, eq. (2)
    ├── Operator: demonstrate                 the user takes the part
    ├── Follow and record (Parallel)          succeeds with its first child
    │   ├── IBVS follow                       ← swappable: ``follow=``
    │   └── Record trajectory
    ├── Capture RF2
    ├── Compute DFP (eq. 3)
    ├── Operator: release
    └── Save taught skill

A new task swaps leaves by argument, e.g. ``teaching_tree(marker, follow=MyFollower(...))``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import py_trees
from py_trees.common import ParallelPolicy

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE
from tendtree.behaviours.capture_reference import CaptureReference
from tendtree.behaviours.compute_dfp import ComputeDFP
from tendtree.behaviours.hold_for_camera import HoldForCamera
from tendtree.behaviours.ibvs_follow import IbvsFollow, IbvsFollowConfig
from tendtree.behaviours.move_to_pose import MoveToPose
from tendtree.behaviours.namespace import tag_namespace
from tendtree.behaviours.operator_request import DefineGrasp, OperatorRequest
from tendtree.behaviours.record_trajectory import RecordTrajectory
from tendtree.behaviours.save_skill import SaveTaughtSkill
from tendtree.skills import operator as op
from tendtree.skills.config_io import Config, field
from tendtree.skills.reference_pose import DVSP_LIFT_M
from tendtree.trees.structure import mark_slot


@dataclass(frozen=True)
class MarkerSpec:
    """The visual feature the teaching follows: an ArUco marker (4X4_50) of known size."""

    marker_id: int = 7
    side_m: float = 0.012


@dataclass(frozen=True)
class TeachingConfig(Config):
    """Parameters of the teaching tree."""

    dgp_standoff_m: float = field(
        0.002,
        "the robot stops this far above the DGP (no contact while teaching) [m]",
        unit="m",
        bounds=(0.0, 0.05),
    )
    dvsp_lift_m: float = field(
        DVSP_LIFT_M,
        "how far the robot moves back along the tool from the DGP to the DVSP [m]",
        unit="m",
        bounds=(0.02, 0.3),
    )
    follow: IbvsFollowConfig = field(default_factory=IbvsFollowConfig, doc="IBVS following")
    correct_residual: bool = field(
        False, "remove IBVS's residual at RF2 when computing the DFP (see ComputeDFP)"
    )


def skill_metadata(method: str, metadata: dict[str, Any] | None = None) -> dict[str, Any]:
    """The metadata a taught skill records: robot, tool, cell summary and teaching method."""
    base = {"robot": "UR5e", "tool": "suction cup + eye-in-hand camera", "cell": {}}
    return base | dict(metadata or {}) | {"teaching_method": method}


def move_up_to_dvsp(lift_m: float, namespace: str) -> py_trees.behaviour.Behaviour:
    """The move from the DGP ``lift_m`` back along the tool to the DVSP, which it writes."""
    return MoveToPose(
        keys.BASE_T_DGP,
        tool_offset=(0.0, 0.0, -lift_m),
        write_key=keys.BASE_T_DVSP,
        name="Move up to DVSP",
        namespace=namespace,
    )


def move_and_record(
    name: str, mover: py_trees.behaviour.Behaviour, namespace: str
) -> py_trees.composites.Parallel:
    """``mover`` beside a trajectory recorder; succeeds (or fails) with ``mover``."""
    return py_trees.composites.Parallel(
        name=name,
        policy=ParallelPolicy.SuccessOnSelected(children=[mover], synchronise=False),
        children=[mover, RecordTrajectory(namespace=namespace)],
    )


def teaching_tree(
    marker: MarkerSpec,
    *,
    config: TeachingConfig | None = None,
    out_dir: str | Path | None = None,
    metadata: dict[str, Any] | None = None,
    namespace: str = DEFAULT_NAMESPACE,
    define_grasp: py_trees.behaviour.Behaviour | None = None,
    follow: py_trees.behaviour.Behaviour | None = None,
) -> py_trees.behaviour.Behaviour:
    """The teaching tree; ``define_grasp`` and ``follow`` swap the grasp definition and the
    following leaf (both marked as swap slots)."""
    cfg = config or TeachingConfig()
    ns = namespace
    meta = skill_metadata("ibvs", metadata)
    follower = follow or IbvsFollow(
        marker_id=marker.marker_id, marker_side_m=marker.side_m, config=cfg.follow, namespace=ns
    )
    grasp = define_grasp or DefineGrasp(namespace=ns)
    follow_and_record = move_and_record("Follow and record", mark_slot(follower, "follow"), ns)
    root = py_trees.composites.Sequence(
        name="Teach",
        memory=True,
        children=[
            mark_slot(grasp, "define_grasp"),
            MoveToPose(
                keys.BASE_T_DGP,
                tool_offset=(0.0, 0.0, -cfg.dgp_standoff_m),
                name="Move to DGP",
                namespace=ns,
            ),
            move_up_to_dvsp(cfg.dvsp_lift_m, ns),
            CaptureReference(
                "rf1", marker_id=marker.marker_id, marker_side_m=marker.side_m, namespace=ns
            ),
            OperatorRequest(op.DEMONSTRATE, name="Operator: demonstrate", namespace=ns),
            follow_and_record,
            CaptureReference(
                "rf2", marker_id=marker.marker_id, marker_side_m=marker.side_m, namespace=ns
            ),
            ComputeDFP(correct_residual=cfg.correct_residual, namespace=ns),
            OperatorRequest(op.RELEASE, name="Operator: release", namespace=ns),
            SaveTaughtSkill(
                marker_id=marker.marker_id,
                marker_side_m=marker.side_m,
                metadata=meta,
                out_dir=out_dir,
                namespace=ns,
            ),
        ],
    )
    return tag_namespace(root, ns)


def hold_before_captures(
    root: py_trees.composites.Sequence, duration_s: float, namespace: str
) -> py_trees.composites.Sequence:
    """Insert a :class:`~tendtree.behaviours.hold_for_camera.HoldForCamera` before every
    reference capture of a teaching tree (a camera whose frames arrive late)."""
    for i, child in reversed(list(enumerate(root.children))):
        if isinstance(child, CaptureReference):
            root.insert_child(
                HoldForCamera(
                    duration_s, name=f"Hold for {child.name[8:]} frame", namespace=namespace
                ),
                i,
            )
    return root
