"""A force-bounded spiral search: the spiral of :mod:`tendtree.skills.spiral` with compliant
lateral axes, for a fallback that must stay as gentle as the RRRL policy.

Why the plain spiral is not gentle. Its lateral axes are position-held: the set point moves on
the spiral whatever resists it, and the cup's bending spring turns any lag of the part into
force. Measured on drawn cells (population 8181, cells 81 43 16 39, holder displaced 2-4 mm,
``tendtree bench --insertion spiral``): the holder force peaks at 29-34 N with the part 9-12 mm
deep in the bore - it has dropped in, and the set point, still on its way round the spiral,
drags it against the bore's wall until the depth threshold is reached - and at up to 25 N on
the holder's top where the part catches on the bore's edge. The press force (10 N) is not the
cause: Fz never exceeds 11 N.

The bound. :class:`ForceBoundedSpiral` makes x and y compliant too: the commanded lateral force
is a spring pulling the TCP toward the spiral's set point, saturated at ``lateral_force_n``, so
nothing drags harder than that. The set point runs on the robot clock as in the plain spiral:
where the part catches on the bore's edge the saturated pull turns with the set point going
round and frees it (a clock that waited for a lagging TCP was tried: on population 8181 cell 81
the part then stayed hooked on the rim, 0.8 mm from the bore's axis, until the budget ran out;
without the wait it seated). Once the TCP has dropped ``drop_m`` below the depth it searched at, the
part is in the bore's mouth: the lateral force goes to zero (the bore's wall centres the part,
nothing drags it) and the press rises to ``seat_force_n`` to seat it. The holder then carries
about the press force and the saturated lateral force, not the cup's spring at full lag.

Measured (tree level, population bench trials). With a 5 N press and 7 N lateral: alone on
25 trials of those cells 25/25 seated, holder force max 10.2 N, mean 14.4 s (plain spiral
25/25, max 31.0 N, 17.1 s); as RRRL's fallback (``rrrl+gentle-spiral``) it rescued 15 of 15
failed RRRL searches on population 8181, 8 of 9 on 5151, 7 of 10 on 9797: on high-friction
cells (0.97) the part, 2 mm behind the TCP by the cup's bending, could not follow the set
point. With the defaults, 4 N and 8 N (friction at most half the pull): 15/15, 9/9 and 10/10,
every rescued search <= 11.9 N, 17-37 s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tendtree.skills.config_io import Config, field
from tendtree.skills.errors import ConfigError, SensorError
from tendtree.skills.spiral import Spiral, SpiralConfig


@dataclass(frozen=True)
class SpiralForceBound(Config):
    """The force bound of :class:`ForceBoundedSpiral` (the spiral's geometry stays in
    :class:`~tendtree.skills.spiral.SpiralConfig`)."""

    press_force_n: float = field(
        4.0,
        "press along the tool axis while searching [N]. 4 N: the friction it causes on the "
        "holder's top (friction coefficients up to 1.0 in the population) stays at half "
        "lateral_force_n, so the part can still slide.",
        unit="N",
        positive=True,
        bounds=(0.0, 30.0),
    )
    lateral_force_n: float = field(
        8.0,
        "saturation of the lateral force toward the spiral's set point [N].",
        unit="N",
        positive=True,
        bounds=(0.0, 30.0),
    )
    lateral_gain_n_m: float = field(
        8000.0,
        "stiffness of the lateral spring toward the set point [N/m] (8 N at 1 mm of lag).",
        unit="N/m",
        positive=True,
        bounds=(0.0, 1e5),
    )
    drop_m: float = field(
        1.0e-3,
        "the part is in the bore's mouth once the TCP is this much deeper than the depth it "
        "searched at [m] (then no lateral force, the seat force).",
        unit="m",
        positive=True,
        bounds=(0.0, 0.01),
    )
    settle_time_s: float = field(
        0.5,
        "the searched-at depth is the deepest in this time after contact (the cup's axial "
        "spring compresses first) [s].",
        unit="s",
        bounds=(0.0, 5.0),
    )
    seat_force_n: float = field(
        10.0,
        "press along the tool axis once the part is in the mouth [N] (the RRRL actions' "
        "axial amplitude).",
        unit="N",
        positive=True,
        bounds=(0.0, 30.0),
    )
    lateral_speed_m_s: float = field(
        0.01,
        "force-mode speed limit of the compliant lateral axes [m/s].",
        unit="m/s",
        positive=True,
        bounds=(0.0, 0.25),
    )


class ForceBoundedSpiral:
    """The spiral search's commands under a :class:`SpiralForceBound`, period by period.

    Args:
        spiral: the spiral's geometry and budget.
        bound: the force bound.
        t_start: robot time of contact, when the search starts [s].
        depth_m: the TCP's depth then [m].
    """

    def __init__(
        self, spiral: SpiralConfig, bound: SpiralForceBound, t_start: float, depth_m: float
    ) -> None:
        if not (math.isfinite(t_start) and math.isfinite(depth_m)):
            raise ConfigError(f"t_start and depth must be finite, got {t_start!r}, {depth_m!r}")
        self.spiral = Spiral(spiral, t_start=t_start)
        self.bound = bound
        self.t_start = float(t_start)
        self.search_depth_m = float(depth_m)
        self.dropped = False

    def step(self, t: float, tcp_xy: np.ndarray, depth_m: float) -> np.ndarray:
        """The task-frame wrench to command at robot time ``t`` (6,) [N, N·m].

        Args:
            t: robot time [s].
            tcp_xy: the TCP's offset from the search's start in the task frame's xy plane [m].
            depth_m: the TCP's depth now [m].

        Raises:
            SensorError: a non-finite time, TCP offset or depth (it would command a NaN force).
        """
        b = self.bound
        xy = np.asarray(tcp_xy, dtype=np.float64)[:2]
        if not (math.isfinite(t) and math.isfinite(depth_m) and np.all(np.isfinite(xy))):
            raise SensorError(
                f"gentle spiral: non-finite t {t!r}, TCP xy {xy!r} or depth {depth_m!r}"
            )
        if float(t) - self.t_start <= b.settle_time_s:
            self.search_depth_m = max(self.search_depth_m, float(depth_m))
        elif float(depth_m) >= self.search_depth_m + b.drop_m:
            self.dropped = True
        w = np.zeros(6)
        if self.dropped:
            w[2] = b.seat_force_n
            return w
        f = b.lateral_gain_n_m * (np.asarray(self.spiral.offset(t)) - xy)
        norm = float(np.linalg.norm(f))
        if norm > b.lateral_force_n:
            f *= b.lateral_force_n / norm
        w[:2] = f
        w[2] = b.press_force_n
        return w
