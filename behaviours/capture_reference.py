"""Capture a reference photo: image, sub-pixel marker corners, marker pose, robot pose.

At the DVSP this is RF1 and the leaf also computes the relative pose of eq. (2),
``cam_T_obj = (tcp_T_cam)^-1 · (base_T_dvsp)^-1 · base_T_dgp``; at the end it is RF2.
"""

from __future__ import annotations

from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.skills.reference_photo import take_reference_photo
from tendtree.skills.reference_pose import relative_pose


class CaptureReference(RobotLeaf):
    """Take RF1 (``which='rf1'``) or RF2 (``'rf2'``); retries for ``timeout_s`` while the marker
    is not seen (the robot holds still), then fails with the reason."""

    moves = False

    def __init__(
        self,
        which: str,
        *,
        marker_id: int,
        marker_side_m: float,
        timeout_s: float = 1.0,
        name: str | None = None,
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        if which not in ("rf1", "rf2"):
            raise ValueError(f"which must be 'rf1' or 'rf2', got {which!r}")
        super().__init__(name or f"Capture {which.upper()}", namespace)
        self.which, self.marker_id, self.side, self.timeout_s = (
            which,
            marker_id,
            marker_side_m,
            timeout_s,
        )
        self.writes(keys.RF1 if which == "rf1" else keys.RF2)
        if which == "rf1":
            self.reads(keys.BASE_T_DGP)
            self.writes(keys.CAM_T_OBJ)

    def step(self) -> Status:
        photo = take_reference_photo(self.robot, self.marker_id, self.side)
        if photo is None:
            if self.elapsed > self.timeout_s:
                return self.fail(f"marker {self.marker_id} not visible for {self.which.upper()}")
            return Status.RUNNING
        if self.which == "rf1":
            self.bb.set(keys.RF1, photo)
            dgp = self.bb.get(keys.BASE_T_DGP)
            self.bb.set(
                keys.CAM_T_OBJ, relative_pose(self.robot.tcp_T_cam(), photo.base_T_tcp, dgp)
            )
        else:
            self.bb.set(keys.RF2, photo)
        return Status.SUCCESS
