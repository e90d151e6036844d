"""Compute the desired final pose (DFP) from RF2, eq. (3): ``base_T_tcp · tcp_T_cam · cam_T_obj``.

With ``correct_residual`` the leaf also removes IBVS's residual misalignment at RF2, using the
marker poses estimated in RF1 and RF2: ``DFP = base_T_tcp · tcp_T_cam · cam_T_m2 · (cam_T_m1)^-1 ·
cam_T_obj`` (equal to eq. (3) when the features match the reference exactly).
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.skills.reference_pose import desired_final_pose
from tendtree.skills.transforms import inv_T


class ComputeDFP(RobotLeaf):
    moves = False

    def __init__(
        self,
        *,
        correct_residual: bool = False,
        name: str = "Compute DFP (eq. 3)",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name, namespace)
        self.correct_residual = correct_residual
        self.reads(keys.RF1, keys.RF2, keys.CAM_T_OBJ)
        self.writes(keys.BASE_T_DFP)

    def step(self) -> Status:
        rf1, rf2 = self.bb.get(keys.RF1), self.bb.get(keys.RF2)
        cam_T_obj = self.bb.get(keys.CAM_T_OBJ)
        if self.correct_residual:
            cam_T_obj = rf2.cam_T_marker @ inv_T(rf1.cam_T_marker) @ cam_T_obj
        dfp = desired_final_pose(rf2.base_T_tcp, self.robot.tcp_T_cam(), cam_T_obj)
        if not np.all(np.isfinite(dfp)):
            return self.fail("the DFP is not finite")
        self.bb.set(keys.BASE_T_DFP, dfp)
        return Status.SUCCESS
