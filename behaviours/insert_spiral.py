"""Spiral-search insertion (the paper's "+ spiral searching" baselines, Park et al. 2020).

Blackboard contract (shared by every insertion leaf, see :mod:`tendtree.behaviours.insertion`):
reads ``PRE_INSERT`` and ``BASE_T_DFP``; zeroes the F/T; succeeds when the TCP has reached
``success_fraction`` of the bore depth along the DFP's tool axis (and stayed ``settle_s``);
writes ``INSERTION`` (``success``, ``reason``, ``time_s``, ``max_wrench_n``, ``depth_m``,
``spiral_radius_m``, ...); stops force mode when it ends or is pre-empted.

Behaviour, all on the robot clock:

1. *contact*: force mode presses along the tool axis of the pre-insertion pose with
   ``spiral.press_force``; an aligned part goes straight in. Contact is a pressing force of
   ``contact_fraction · press_force``; none within ``config.time_budget_s`` fails.
2. *search*: from the contact time ``t0`` the set point of the position-held axes follows the
   Archimedean spiral of :class:`tendtree.skills.spiral.Spiral` in the pre-insertion pose's xy
   plane, ``PRE_INSERT · Trans(dx(t), dy(t), 0)``, streamed with ``servo_tcp`` during force mode
   (UR's program motion: the commanded pose is the reference of the held axes) while z keeps
   pressing. The part drops into the bore when it passes over it; the search fails when the
   spiral reaches ``spiral.max_radius`` or ``spiral.max_time``.

With a force bound (``bound``, :class:`tendtree.skills.spiral_bound.SpiralForceBound`; the
leaf registered as ``gentle-spiral``) the lateral axes are compliant as well: the search presses
with ``bound.press_force_n``, the lateral force pulling the TCP toward the spiral's set point is
saturated, and once the part has dropped into the
mouth it is pressed with ``bound.seat_force_n`` and no lateral force
(:class:`~tendtree.skills.spiral_bound.ForceBoundedSpiral`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from tendtree.behaviours.base import DEFAULT_NAMESPACE
from tendtree.behaviours.insertion import InsertionConfig, InsertionLeaf
from tendtree.skills.errors import ConfigError
from tendtree.skills.robot import ForceModeCommand
from tendtree.skills.spiral import Spiral, SpiralConfig
from tendtree.skills.spiral_bound import ForceBoundedSpiral, SpiralForceBound
from tendtree.skills.transforms import inv_T, make_T


class InsertSpiral(InsertionLeaf):
    """Press and search on a spiral until the part drops in.

    Args:
        config: shared insertion parameters (``time_budget_s``: time allowed to find contact).
        spiral: spiral geometry, speed, press force and search budget.
        bound: a force bound (compliant, saturated lateral axes; its own press force); None:
            the position-held spiral.
        contact_fraction: contact when the pressing force reaches this fraction of
            ``spiral.press_force``.
        name: the leaf's name.
        namespace: the episode's blackboard namespace.
    """

    leaf_name = "spiral"

    def __init__(
        self,
        config: InsertionConfig | None = None,
        *,
        spiral: SpiralConfig | None = None,
        bound: SpiralForceBound | None = None,
        contact_fraction: float = 0.5,
        name: str = "Insert with spiral search",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(config, name=name, namespace=namespace)
        self.spiral_cfg = spiral or SpiralConfig()
        if self.spiral_cfg.press_force <= 0.0:
            raise ConfigError("the spiral's press_force must be > 0 [N] to keep contact")
        if not 0.0 < contact_fraction <= 1.0:
            raise ConfigError(f"contact_fraction must be in (0, 1], got {contact_fraction!r}")
        self.contact_fraction = float(contact_fraction)
        self.bound = bound
        self.spiral: Spiral | None = None
        self.bounded: ForceBoundedSpiral | None = None
        self._bounded_cmd: ForceModeCommand | None = None
        self._pre_inv = np.eye(4)

    @property
    def press_force_n(self) -> float:
        """The press force of the search [N] (the bound's, if any)."""
        return self.spiral_cfg.press_force if self.bound is None else self.bound.press_force_n

    def start(self) -> None:
        self.spiral = None
        self.bounded = None
        self._bounded_cmd = None
        super().start()

    def begin(self) -> None:
        self.robot.force_mode(self.force_command(self.press_force_n))

    def budget_s(self) -> float:
        if self.spiral is None:
            return self.cfg.time_budget_s
        # searching: the spiral's own end decides (plus the settle time of a last-moment drop)
        return (self.spiral.t_start - self.t_start) + self.spiral.duration + self.cfg.settle_s + 1.0

    def control(self) -> str | None:
        r = self.robot
        t = r.time
        if self.spiral is None:
            if r.wrench()[2] < self.contact_fraction * self.press_force_n:
                return None
            if self.bound is not None:
                self.bounded = ForceBoundedSpiral(self.spiral_cfg, self.bound, t, self.depth())
                self.spiral = self.bounded.spiral
            else:
                self.spiral = Spiral(self.spiral_cfg, t_start=t)
        searching = self.bounded is None or not self.bounded.dropped
        if searching and self.spiral.finished(t):
            c = self.spiral_cfg
            if self.spiral.duration < self.spiral.time_to_max_radius:
                return f"spiral search used its {c.max_time:.0f} s budget without finding the bore"
            return (
                f"spiral search reached its maximum radius {c.max_radius * 1e3:.1f} mm "
                "without finding the bore"
            )
        if self.bounded is not None:
            self._bounded_control(self.bounded)
            return None
        dx, dy = self.spiral.offset(t)
        r.servo_tcp(self.pre @ make_T(p=[dx, dy, 0.0]))
        return None

    def _bounded_control(self, search: ForceBoundedSpiral) -> None:
        """Force mode on x, y and z with the bounded search's wrench for this period."""
        r = self.robot
        if self._bounded_cmd is None:  # what stays the same for the whole search, built once
            c, b = self.cfg, search.bound
            rot = c.rotation_limit_rad
            self._pre_inv = inv_T(self.pre)
            self._bounded_cmd = ForceModeCommand(
                task_frame=self.pre,
                selection=np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]),
                wrench=np.zeros(6),
                limits=np.array(
                    [b.lateral_speed_m_s, b.lateral_speed_m_s, c.approach_speed, rot, rot, rot]
                ),
                damping=c.damping,
                gain_scaling=c.gain_scaling,
            )
        xy = (self._pre_inv @ r.tcp_pose())[:2, 3]
        w = search.step(r.time, xy, self.depth())
        r.force_mode(dataclasses.replace(self._bounded_cmd, wrench=w))

    def _record(self, success: bool, reason: str) -> dict[str, Any]:
        rec = super()._record(success, reason)
        t = self.robot.time
        rec["spiral_radius_m"] = 0.0 if self.spiral is None else self.spiral.radius(t)
        if self.bounded is not None:
            rec["dropped"] = self.bounded.dropped
        rec["search_time_s"] = 0.0 if self.spiral is None else max(0.0, t - self.spiral.t_start)
        return rec


class InsertGentleSpiral(InsertSpiral):
    """The spiral search under a force bound (default :class:`SpiralForceBound`): compliant,
    saturated lateral axes (the ``gentle-spiral`` leaf, the fallback of
    ``rrrl+gentle-spiral``). Arguments as :class:`InsertSpiral`'s."""

    leaf_name = "gentle-spiral"

    def __init__(
        self,
        config: InsertionConfig | None = None,
        *,
        bound: SpiralForceBound | None = None,
        name: str = "Insert with gentle spiral search",
        **options: Any,
    ) -> None:
        bound = bound if bound is not None else SpiralForceBound()
        super().__init__(config, bound=bound, name=name, **options)
