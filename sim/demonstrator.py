"""The simulated demonstrator: a human hand carrying the part along a smooth, slightly shaky path.

The path is a chain of minimum-jerk segments between via points (pick place, lift, over the box,
above the bore, seated), with hand tremor: band-limited noise around ``tremor_hz`` that fades out
while the part enters the bore (the bore guides a careful hand). The hand holds the part through a
soft weld to a mocap body (see :mod:`tendtree.sim.cell`), never as a bare mocap body.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tendtree.sim.config import DemonstratorConfig
from tendtree.skills.transforms import make_T, rot_z


def min_jerk(s: np.ndarray | float) -> np.ndarray | float:
    """Minimum-jerk profile 10s³ − 15s⁴ + 6s⁵ for s in [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 + s * (-15.0 + 6.0 * s))


@dataclass
class _Segment:
    t0: float
    t1: float
    p0: np.ndarray
    p1: np.ndarray
    yaw0: float
    yaw1: float
    tremor: float  # tremor scale on this segment [0, 1]


class Demonstrator:
    """A planned demonstration: part poses over time.

    Args:
        cfg: demonstrator parameters.
        via: part positions (k, 3) [m] (the part frame: bottom centre, z up), first = current.
        yaws: part yaw at each via point [rad].
        t0: start time on the robot clock [s].
        rng: randomness for the tremor.
        careful_last: number of final segments without tremor (inside the bore).
    """

    def __init__(
        self,
        cfg: DemonstratorConfig,
        via: np.ndarray,
        yaws: np.ndarray,
        t0: float,
        rng: np.random.Generator,
        careful_last: int = 1,
    ) -> None:
        self.cfg = cfg
        self.segments: list[_Segment] = []
        t = t0
        n = len(via) - 1
        for k in range(n):
            dist = float(np.linalg.norm(via[k + 1] - via[k]))
            # slow down near the holder: the last segments at a third of the speed
            speed = cfg.speed_m_s * (0.33 if k >= n - careful_last else 1.0)
            dur = max(0.6, 1.875 * dist / speed)  # min-jerk peak speed is 1.875 × the mean
            self.segments.append(
                _Segment(
                    t,
                    t + dur,
                    via[k].copy(),
                    via[k + 1].copy(),
                    float(yaws[k]),
                    float(yaws[k + 1]),
                    0.0 if k >= n - careful_last else 1.0,
                )
            )
            t += dur
        self.t_end_motion = t
        self.t_end = t + cfg.pause_s
        # tremor: sum of sinusoids around the centre frequency, random phases, per axis
        nf = 6
        self._freqs = cfg.tremor_hz * rng.uniform(0.6, 1.4, size=(3, nf))
        self._phases = rng.uniform(0, 2 * np.pi, size=(3, nf))
        self._amp = cfg.tremor_mm * 1e-3 * np.sqrt(2.0 / nf)

    def _tremor(self, t: float) -> np.ndarray:
        return self._amp * np.sin(2 * np.pi * self._freqs * t + self._phases).sum(axis=1)

    def pose(self, t: float) -> np.ndarray:
        """base_T_part (4, 4) the hand aims at, at time t [s]."""
        seg = self.segments[-1]
        for s in self.segments:
            if t < s.t1:
                seg = s
                break
        u = float(min_jerk((t - seg.t0) / (seg.t1 - seg.t0)))
        p = seg.p0 + (seg.p1 - seg.p0) * u
        yaw = seg.yaw0 + (seg.yaw1 - seg.yaw0) * u
        if t < self.t_end_motion:
            # the tremor fades in and out with the segment so that via points stay exact
            fade = np.sin(np.pi * np.clip((t - seg.t0) / (seg.t1 - seg.t0), 0, 1)) ** 2
            p = p + seg.tremor * fade * self._tremor(t)
        return make_T(rot_z(yaw), p)

    def moving(self, t: float) -> bool:
        """Whether the hand is still moving at time t."""
        return t < self.t_end_motion

    def finished(self, t: float) -> bool:
        """Whether the demonstration (motion and final pause) is over."""
        return t >= self.t_end
