"""The teaching tree of the teaching baselines, where the robot itself carries the part
(teach-pendant jogging, hand-guiding in freedrive): the guide leaf is the swap slot.

The baselines run the teaching tree with other leaves: the robot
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

The guide leaves: :class:`~tendtree.behaviours.pendant_teach.PendantTeach`,
:class:`~tendtree.behaviours.hand_guide_teach.HandGuideTeach`; the methods by name are in
:mod:`tendtree.trees.teaching_methods`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import py_trees

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE
from tendtree.behaviours.capture_reference import CaptureReference
from tendtree.behaviours.move_to_pose import MoveToPose
from tendtree.behaviours.namespace import tag_namespace
from tendtree.behaviours.operator_request import DefineGrasp
from tendtree.behaviours.pick import Pick, PickConfig
from tendtree.behaviours.release import Release
from tendtree.behaviours.save_skill import SaveTaughtSkill
from tendtree.skills.config_io import Config, field
from tendtree.skills.reference_pose import DVSP_LIFT_M
from tendtree.trees.structure import mark_slot
from tendtree.trees.teaching import MarkerSpec, move_and_record, move_up_to_dvsp, skill_metadata


@dataclass(frozen=True)
class GuidedTeachingConfig(Config):
    """Parameters of :func:`guided_teaching_tree`."""

    dvsp_lift_m: float = field(
        DVSP_LIFT_M,
        "the DVSP is this far back along the tool from the DGP; RF2 is taken as far back from "
        "the DFP [m]",
        unit="m",
        bounds=(0.02, 0.3),
    )
    pick: PickConfig = field(
        default_factory=PickConfig,
        doc="the pick before the guidance (pick.standoff_m: approach height above the DGP)",
    )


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
    guide_and_record = move_and_record("Guide and record", mark_slot(guide, "guide"), ns)
    root = py_trees.composites.Sequence(
        name="Teach",
        memory=True,
        children=[
            DefineGrasp(namespace=ns),
            move_up_to_dvsp(cfg.dvsp_lift_m, ns),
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
    return tag_namespace(root, ns)
