"""Assemble the taught skill from the blackboard and save it (atomically) when a folder is given."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.skills import taught_skill
from tendtree.skills.errors import ArtefactError


class SaveTaughtSkill(RobotLeaf):
    """Writes TAUGHT_SKILL (and SKILL_DIR when ``out_dir`` is given)."""

    moves = False

    def __init__(
        self,
        *,
        marker_id: int,
        marker_side_m: float,
        metadata: dict[str, Any],
        out_dir: str | Path | None = None,
        name: str = "Save taught skill",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name, namespace)
        self.marker_id, self.side, self.metadata = marker_id, marker_side_m, dict(metadata)
        self.out_dir = None if out_dir is None else Path(out_dir)
        self.reads(
            keys.BASE_T_DGP,
            keys.BASE_T_DVSP,
            keys.CAM_T_OBJ,
            keys.BASE_T_DFP,
            keys.RF1,
            keys.RF2,
            keys.TRAJECTORY,
        )
        self.writes(keys.TAUGHT_SKILL, keys.SKILL_DIR)

    def step(self) -> Status:
        g = self.bb.get
        rf1, rf2 = g(keys.RF1), g(keys.RF2)
        try:
            traj = g(keys.TRAJECTORY)
        except KeyError:
            return self.fail("no trajectory was recorded")
        skill = taught_skill.TaughtSkill(
            base_T_dgp=g(keys.BASE_T_DGP),
            base_T_dvsp=g(keys.BASE_T_DVSP),
            cam_T_obj=g(keys.CAM_T_OBJ),
            base_T_dfp=g(keys.BASE_T_DFP),
            tcp_T_cam=self.robot.tcp_T_cam(),
            intrinsics=self.robot.camera_intrinsics(),
            marker_id=self.marker_id,
            marker_side_m=self.side,
            rf1_corners=rf1.corners,
            rf2_corners=rf2.corners,
            trajectory=traj,
            metadata=self.metadata,
            timestamps={
                "rf1": rf1.time,
                "rf2": rf2.time,
                "servo_start": float(traj.t[0]),
                "servo_end": float(traj.t[-1]),
                "saved": self.robot.time,
            },
        )
        self.bb.set(keys.TAUGHT_SKILL, skill)
        if self.out_dir is not None:
            try:
                path = taught_skill.save(skill, self.out_dir, rf1.image, rf2.image)
            except (OSError, ArtefactError) as e:
                return self.fail(f"could not save the taught skill to {self.out_dir}: {e}")
            self.bb.set(keys.SKILL_DIR, str(path))
        return Status.SUCCESS
