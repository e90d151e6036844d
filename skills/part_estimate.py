"""Where the part is after the cup lets go of it, from the TCP, the cup's deflection and the
wrench.

The robot reports its rigid nominal TCP, but the part hangs on a compliant suction cup: pressed
sideways against a bore wall the bellows bend and the TCP ends millimetres beside the part
(about as far as the lateral force times the cup's lateral compliance), and pressed down the
bellows shorten by the axial force over its axial stiffness. Re-picking the part at the TCP's
pose then misses the seal. :func:`part_grasp_estimate` undoes the deflection measured through
the wrist wrench:

    part - TCP = -c_lat · F_lateral          (F: the tool's force on the environment, base frame)

and takes the height and orientation either from a reference pose the robot knows (the DFP
after an insertion: the released part drops to the bore floor, on the bore's axis) or from the
TCP shortened by the axial compression ``c_ax · F_axial`` (a part set down on a surface).

The result is a grasp pose (base_T_tcp that grasps the part where it is, as it was held), so a
pick can go straight to it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from tendtree.skills.config_io import Config, field


@dataclass(frozen=True)
class CupCompliance(Config):
    """The suction cup's compliance as the wrist sees it (the tool's model)."""

    SECTION: ClassVar[str] = "cup_compliance"

    lateral_m_per_n: float = field(
        2.5e-4,
        "lateral displacement of the part from the TCP per newton of lateral force [m/N] "
        "(the default cell's 50 mm bellows; fitted from tending episodes, docs/write-a-leaf.md)",
        unit="m/N",
        bounds=(0.0, 0.01),
    )
    axial_m_per_n: float = field(
        1.0 / 3000.0,
        "shortening of the bellows per newton along the tool axis [m/N] (1 / axial stiffness)",
        unit="m/N",
        bounds=(0.0, 0.01),
    )


def part_grasp_estimate(
    base_T_tcp: np.ndarray,
    wrench_tcp: np.ndarray,
    compliance: CupCompliance,
    reference: np.ndarray | None = None,
) -> np.ndarray:
    """The grasp pose of the part where it is (see the module docstring).

    Args:
        base_T_tcp: the TCP while the cup still holds the part (4, 4).
        wrench_tcp: the wrist wrench (6,) in the TCP frame [N, N·m] (tool on environment).
        compliance: the cup's compliance.
        reference: a grasp pose (4, 4) whose height and orientation the part is known to have
            (the DFP after an insertion); None: from the TCP and the axial compression.

    Returns:
        base_T_tcp that grasps the part (4, 4).
    """
    T = np.asarray(base_T_tcp, float)
    R = T[:3, :3]
    f_base = R @ np.asarray(wrench_tcp, float)[:3]
    z = R[:, 2]
    f_lateral = f_base - z * float(f_base @ z)
    out = T.copy() if reference is None else np.asarray(reference, float).copy()
    p = T[:3, 3] - compliance.lateral_m_per_n * f_lateral
    if reference is None:
        # pressed along the tool axis the bellows shorten: the part's face is that much nearer
        # the flange than the nominal TCP
        p = p - z * compliance.axial_m_per_n * float(f_base @ z)
        out[:3, 3] = p
    else:
        # in the reference's horizontal plane, the reference's height along its axis
        zr = out[:3, 2]
        out[:3, 3] = p + zr * float((out[:3, 3] - p) @ zr)
    return out
