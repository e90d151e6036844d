"""Scripted set-ups on the simulated cell for checks, tests and training resets.

Each drives a :class:`SimRobot` with blocking helpers (not leaves) and uses the cell's ground
truth where a real set-up would use a person's hands.
"""

from __future__ import annotations

import numpy as np

from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.errors import TendtreeError
from tendtree.skills.robot import ForceModeCommand
from tendtree.skills.scripted import hold, move_tcp_linear
from tendtree.skills.transforms import make_T


def grasp_part(robot: SimRobot, press: float = 0.001) -> np.ndarray:
    """Pick the part where it lies with a centred grasp and lift it 12 cm; returns part_T_tcp
    of the hanging part (cup relaxed).

    Raises:
        TendtreeError: the cup did not seal.
    """
    cell = robot.cell
    g = cell.grasp_pose_true()
    move_tcp_linear(robot, g @ make_T(p=[0, 0, -0.02]), 1.2)
    robot.set_suction(True)
    move_tcp_linear(robot, g @ make_T(p=[0, 0, press]), 0.6, settle=0.1)
    if not robot.suction_sealed():
        raise TendtreeError("grasp_part: the cup did not seal on the part")
    move_tcp_linear(robot, robot.tcp_pose() @ make_T(p=[0, 0, -0.12]), 0.8)
    return np.linalg.inv(cell.part_pose()) @ robot.tcp_pose()


def true_dfp(robot: SimRobot, part_T_tcp: np.ndarray) -> np.ndarray:
    """The TCP pose that seats the part held with ``part_T_tcp`` in the true holder."""
    return robot.cell.seated_part_pose() @ part_T_tcp


def carry_above_holder(
    robot: SimRobot,
    part_T_tcp: np.ndarray,
    offset_xy: tuple[float, float] = (0.0, 0.0),
    clearance: float = 0.003,
) -> np.ndarray:
    """Bring the held part above the bore (true pose), displaced by ``offset_xy`` [m] in the
    holder's plane, with ``clearance`` [m] between the part's bottom and the holder's top.
    Returns the TCP pose reached."""
    cell = robot.cell
    g = cell.geometry
    dfp = true_dfp(robot, part_T_tcp)
    above = dfp.copy()
    above[:3, 3] += g.base_T_holder_true[:3, :3] @ np.array(
        [offset_xy[0], offset_xy[1], g.bore_depth + clearance]
    )
    high = above.copy()
    high[2, 3] = max(above[2, 3], g.holder_top_z + cell.cfg.holder.box_height_mm / 1e3 + 0.12)
    start = robot.tcp_pose()
    start_high = start.copy()
    start_high[2, 3] = high[2, 3]
    move_tcp_linear(robot, start_high, 1.0, settle=0.0)
    move_tcp_linear(robot, high, 1.5, settle=0.0)
    move_tcp_linear(robot, above, 1.5, settle=0.3)
    return above


def press(
    robot: SimRobot, force: float, seconds: float, speed_limit: float = 0.02
) -> dict[str, float]:
    """Force mode along the tool axis (task frame = current TCP) pushing with ``force`` [N] for
    ``seconds``; returns the wrist Fz and holder force statistics over the last half second."""
    robot.zero_ft()
    cmd = ForceModeCommand(
        task_frame=robot.tcp_pose(),
        selection=np.array([0, 0, 1, 0, 0, 0.0]),
        wrench=np.array([0, 0, force, 0, 0, 0.0]),
        limits=np.array([0.01, 0.01, speed_limit, 0.05, 0.05, 0.05]),
    )
    robot.force_mode(cmd)
    n = int(round(seconds / robot.period))
    tail = int(round(0.5 / robot.period))
    fz, fh, pen = [], [], []
    for i in range(n):
        robot.sync()
        if i >= n - tail:
            fz.append(robot.wrench()[2])
            fh.append(robot.cell.holder_force())
            pen.append(robot.cell.penetration())
    robot.force_mode_stop()
    hold(robot, 0.05)
    return {
        "wrist_fz_mean": float(np.mean(fz)),
        "wrist_fz_std": float(np.std(fz)),
        "holder_mean": float(np.mean(fh)),
        "holder_max": float(np.max(fh)),
        "penetration_max": float(np.max(pen)),
    }
