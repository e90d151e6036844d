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
pick can go straight to it. An error in ``c_lat`` is an error of the re-pick: the part is then
held that far off where the next station's taught DFP expects it, and the next search starts
that much further from its bore (with the default cell's 50 mm bellows the old 2.5e-4 m/N left
0.6-0.9 mm at every re-pick after a 10 N insertion). :func:`fit_lateral_compliance` fits
``c_lat`` from pairs of (wrench, part displacement from the TCP) that a tool's owner measures;
:mod:`tendtree.experiments.cup_compliance` measures them in the simulated cell.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from tendtree.skills.config_io import Config, field
from tendtree.skills.errors import ConfigError


@dataclass(frozen=True)
class CupCompliance(Config):
    """The suction cup's compliance as the wrist sees it (the tool's model)."""

    SECTION: ClassVar[str] = "cup_compliance"

    lateral_m_per_n: float = field(
        3.4e-4,
        "lateral displacement of the part from the TCP per newton of lateral force [m/N] "
        "(the default cell's 50 mm bellows, fitted from 39 insertions at holder yaws 0, ±30 "
        "and 60° by benchmarks/cup_compliance.py, rms 0.18 mm; docs/write-a-leaf.md)",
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


def fit_lateral_compliance(
    wrenches_tcp: np.ndarray, displacements_tcp: np.ndarray
) -> tuple[float, float]:
    """The lateral compliance ``c_lat`` that best explains measured cup deflections.

    Each sample is one moment with the part held and pushed sideways (e.g. the end of an
    insertion): the wrist wrench and how far the part's grasp point has moved from where the
    straight cup holds it, both in the TCP frame. The model is the module's,
    ``d_xy = -c_lat · F_xy``, fitted by least squares over the x and y components.

    Args:
        wrenches_tcp: (n, 6) wrist wrenches [N, N·m], TCP frame, tool on environment.
        displacements_tcp: (n, 3) displacements of the part from its straight-cup place [m],
            TCP frame.

    Returns:
        ``(c_lat [m/N], rms residual of the lateral displacement [m])``.

    Raises:
        ConfigError: shapes differ, values are not finite, or the lateral forces are all zero.
    """
    w = np.asarray(wrenches_tcp, float)
    d = np.asarray(displacements_tcp, float)
    if w.ndim != 2 or w.shape[1] != 6 or d.shape != (len(w), 3):
        raise ConfigError(
            f"fit_lateral_compliance needs (n, 6) wrenches and (n, 3) displacements, got "
            f"{w.shape} and {d.shape}"
        )
    if not (np.isfinite(w).all() and np.isfinite(d).all()):
        raise ConfigError("fit_lateral_compliance: wrenches and displacements must be finite")
    f = w[:, :2].ravel()
    x = d[:, :2].ravel()
    ff = float(f @ f)
    if ff <= 0.0:
        raise ConfigError("fit_lateral_compliance: no lateral force in any sample")
    c = -float(f @ x) / ff
    rms = float(np.sqrt(np.mean((x + c * f) ** 2)))
    return c, rms
