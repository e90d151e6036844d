"""The camera's lag behind the part while IBVS follows, from the simulated cell's ground truth.

A post-tick hook for :func:`tendtree.experiments.teach_sim.teach_in_sim`: at every control
period while the follow leaf runs, the distance between the camera and where it would be had
it kept the pose relative to the part it had when following started (RF1) [m]. What the
follower's own error (pixels of a frame that may be late) cannot show: how far behind the part
the camera really is.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from py_trees.common import Status

from tendtree.behaviours.ibvs_follow import IbvsFollow
from tendtree.skills.transforms import inv_T


class TrackingLag:
    """Post-tick hook: ``lags`` [m], one per control period while IBVS follows."""

    def __init__(self) -> None:
        self.part_T_cam: np.ndarray | None = None
        self.lags: list[float] = []

    def __call__(self, tree: Any, robot: Any) -> None:
        leaf = next((n for n in tree.root.iterate() if isinstance(n, IbvsFollow)), None)
        if leaf is None or leaf.status is not Status.RUNNING:
            return
        cam = robot.tcp_pose() @ robot.tcp_T_cam()
        part = robot.cell.part_pose()
        if self.part_T_cam is None:
            self.part_T_cam = inv_T(part) @ cam
        want = part @ self.part_T_cam
        self.lags.append(float(np.linalg.norm(want[:3, 3] - cam[:3, 3])))

    def percentile_mm(self, q: float) -> float:
        """The ``q``-th percentile of the lag [mm] (NaN before any)."""
        return 1e3 * float(np.percentile(self.lags, q)) if self.lags else float("nan")
