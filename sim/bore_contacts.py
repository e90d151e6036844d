"""BoreContacts: the part is collided only with the bore pieces it can reach this period.

The round bore is a ring of ~100 boxes (wall, mouth, chamfer). MuJoCo's midphase passes most of
them whenever the part is in or over the bore (their bounding boxes overlap the part's), and a
mesh-box test costs a few microseconds: three quarters of a contact period went into proving
that boxes the part does not touch are not touched.

A piece and the part are disjoint when some direction u separates them: the part's support
along u (its largest u·x) stays below the piece's smallest u·x. The part is the convex hull of
its rims (circles, :func:`tendtree.sim.scene.part_rims`); the support of a circle with centre c,
unit axis a and radius ρ along a unit u is ``u·c + ρ·sqrt(1 − (u·a)²)``. Each piece is tried
along three directions, its smallest u·x taken from its corners (holder frame): the normal of
its bore-side face (the −x face, the scene's convention), the horizontal direction from the
bore axis to the piece (the one that separates a chamfer piece from a part deep in the bore,
where the chamfer's plane would not), and straight down (the part above the piece). A piece
that one of them separates by more than ``REACH_M`` cannot touch the part: with margin 0 MuJoCo
would make no contact there, so leaving the pair out changes nothing in the physics. A piece
separated by more than ``KEEP_M`` is moved to the ``FAR_FROM_PART`` collision bit, which the
robot's geoms (and the sealed cup's) still collide with and the part does not; the pieces in
between are kept colliding (a pair that does not touch adds no contact, so any superset of the
reachable pieces gives the same contacts).

The test runs on the part's pose in ``qpos``, the pose the next step's collision detection uses.
It is repeated only when the part may have closed the smallest gap found: the part is
symmetric about its axis, so between two poses no point of it moves more than ``|Δp| + θ·L``
(Δp of its bottom centre, θ the angle between the axes, L its largest distance from the bottom
centre), and a resting or slowly moving part costs a few float operations per period. The
band ``KEEP_M`` − ``REACH_M`` is what a part sliding along the wall may travel before the test
is due again: with no band it was due at most periods of a search (the next piece along the wall
is always close), with 0.2 mm at about one in fourteen, for a few more pieces left in.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from tendtree.sim.scene import BORE_PIECES, ENV, FAR_FROM_PART, PART, ROBOT, CellGeometry

#: A piece counts as reachable when the part's support comes this close to it [m]: far above
#: rounding, far below the bore's clearance.
REACH_M = 1e-5
#: Pieces within this of the part stay colliding with it [m] (at least ``REACH_M``): the band
#: above ``REACH_M`` spares the test while the part moves less than it.
KEEP_M = 2e-4


class BoreContacts:
    """Switches the part's contacts with the bore pieces on and off, period by period.

    Args:
        model: the compiled cell (its bore pieces are named ``<prefix>bore<k>``,
            ``<prefix>mouth<k>``, ``<prefix>chamfer<k>`` in the body ``body``).
        geometry: the cell's geometry (part rims).
        body: the holder's body (one BoreContacts per station: ``holder``, ``holder_B``, ...).
        prefix: the station's name prefix of its pieces ("" for the first holder).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        geometry: CellGeometry,
        body: str = "holder",
        prefix: str = "",
    ) -> None:
        self._model = model
        holder = model.body(body).id
        pieces = tuple(prefix + p for p in BORE_PIECES)
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
        ids, axes, low, top, reach = [], [], [], [], 0.0
        for g in range(model.ngeom):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            kind = name.rstrip("0123456789")
            if model.geom_bodyid[g] != holder or kind not in pieces or kind == name:
                continue
            flat = np.zeros(9)
            mujoco.mju_quat2Mat(flat, model.geom_quat[g])
            R = flat.reshape(3, 3)
            c, h = model.geom_pos[g], model.geom_size[g]
            corners = c + (signs * h) @ R.T  # (8, 3) holder frame
            outward = np.array([c[0], c[1], 0.0]) / np.hypot(c[0], c[1])
            u = np.array([R[:, 0], outward])  # (2, 3): the bore-side face's normal, outward
            ids.append(g)
            axes.append(u)
            low.append((corners @ u.T).min(axis=0))
            top.append(float(corners[:, 2].max()))
            reach = max(reach, float(np.hypot(corners[:, 0], corners[:, 1]).max()))
        self._ids = np.array(ids, dtype=int)
        self._axes = np.array(axes).reshape(-1, 3)  # (2k, 3): two per piece, holder frame
        self._low = np.array(low).reshape(-1)  # (2k,) the piece's smallest u·x
        self._top = np.array(top)  # (k,)
        self._pieces_radius = reach  # every piece lies within this of the holder's axis [m]
        self._pieces_top = float(self._top.max()) if ids else 0.0
        self._rims = np.array(geometry.part_rims)  # (r, 2): height, radius
        self._rim_z, self._rim_r = self._rims[:, :1].copy(), self._rims[:, 1:].copy()  # (r, 1)
        self._rim_list = [(float(h), float(r)) for h, r in self._rims]
        self._part_size = float(np.max(np.hypot(self._rims[:, 0], self._rims[:, 1])))
        R_h = np.zeros(9)
        mujoco.mju_quat2Mat(R_h, model.body_quat[holder])
        self._holder_R = R_h.reshape(3, 3)  # the holder is a static child of the world
        self._holder_p = model.body_pos[holder].copy()
        self._part_qpos = model.jnt_qposadr[model.joint("part_free").id]
        self._reachable = np.ones(len(ids), bool)
        # the pose of the last test and the smallest gap it found to a piece left out [m]
        self._tested: tuple[float, ...] = ()
        self._gap = 0.0
        self.reset()

    def reset(self) -> None:
        """Every piece collides with the part (always correct; the next update narrows it)."""
        self._set(np.ones(len(self._ids), bool))
        self._tested, self._gap = (), 0.0

    def reachable(self) -> np.ndarray:
        """Which pieces (in model order) collide with the part in the coming step: every piece
        it may touch and those within ``KEEP_M`` of it (a copy)."""
        return self._reachable.copy()

    def update(self, data: mujoco.MjData) -> None:
        """Narrow the part's contacts to the pieces it can reach at ``data.qpos``."""
        if not len(self._ids):
            return
        x0, y0, z0, w, x, y, z = data.qpos[self._part_qpos : self._part_qpos + 7].tolist()
        s = 1.0 / (w * w + x * x + y * y + z * z)
        pose = (
            x0,
            y0,
            z0,
            2 * (x * z + w * y) * s,
            2 * (y * z - w * x) * s,
            1 - 2 * (x * x + y * y) * s,
        )
        if self._tested:
            dp = math.dist(pose[:3], self._tested[:3])
            da = math.dist(pose[3:], self._tested[3:])  # chord: the angle is at most π/2 of it
            if dp + 0.5 * math.pi * da * self._part_size < self._gap:
                return  # no point of the part can have crossed the smallest gap
        # the part's bottom centre and axis in the holder frame
        pose_a = np.array(pose)
        # ndarray.dot: the BLAS gemv of `@` on these contiguous operands, at half its cost
        p = (pose_a[:3] - self._holder_p).dot(self._holder_R)
        a = pose_a[3:].dot(self._holder_R)
        px, py, pz = p.tolist()
        far = max(
            math.hypot(px, py) - self._pieces_radius - self._part_size,
            pz - self._pieces_top - self._part_size,
        )
        if far > 0.0:
            # out of reach of every piece, and will be until it has moved `far`: any choice of
            # pieces is exact meanwhile, keep the last one
            self._tested, self._gap = pose, far
            return
        ua = self._axes.dot(a)  # (2k,)
        lateral = np.sqrt(np.maximum(1.0 - ua * ua, 0.0))
        support = self._axes.dot(p) + (self._rim_z * ua + self._rim_r * lateral).max(axis=0)
        gap_axes = (self._low - support).reshape(-1, 2).max(axis=1)  # (k,) along the best axis
        # the rims' lowest point, on floats (three rims: numpy's dispatch would cost more)
        az = float(a[2])
        sin_tilt = math.sqrt(max(1.0 - az * az, 0.0))
        lowest = pz + min(h * az - r * sin_tilt for h, r in self._rim_list)
        gap = np.maximum(gap_axes, lowest - self._top)  # (k,) separation of each piece [m]
        reachable = gap <= KEEP_M  # the reachable pieces (gap <= REACH_M) and the band
        if reachable.tobytes() != self._reachable.tobytes():
            self._set(reachable)
        self._tested = pose
        out_of_reach = gap[~reachable]
        self._gap = float(out_of_reach.min()) - REACH_M if out_of_reach.size else 0.0

    def _set(self, reachable: np.ndarray) -> None:
        m = self._model
        m.geom_contype[self._ids] = np.where(reachable, ENV, FAR_FROM_PART)
        m.geom_conaffinity[self._ids] = np.where(reachable, ROBOT | PART, ROBOT)
        self._reachable = reachable
