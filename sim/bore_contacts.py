"""BoreContacts: the part is collided only with the bore pieces it can reach this period.

The round bore is a ring of ~100 boxes (wall, mouth, chamfer). MuJoCo's midphase passes most of
them whenever the part is in or over the bore (their bounding boxes overlap the part's), and a
mesh-box test costs a few microseconds: three quarters of a contact period went into proving
that boxes the part does not touch are not touched.

Each piece is a box whose −x face bounds the bore (the scene's convention), so the piece lies in
the half-space ``{x : n·x ≥ o}`` of that face and below its top ``z_top`` (holder frame). The
part is the convex hull of its rims (circles, :func:`tendtree.sim.scene.part_rims`); the
support of a circle with centre c, unit axis a and radius ρ in a unit direction n is
``n·c + ρ·sqrt(1 − (n·a)²)``. A piece whose half-space the part's support does not reach, or
whose top lies below the part's lowest point, cannot touch the part: with margin 0 MuJoCo would
make no contact there, so leaving the pair out changes nothing in the physics. Such a piece is
moved to the ``FAR_FROM_PART`` collision bit, which the robot's geoms (and the sealed cup's)
still collide with and the part does not.

The test runs on the part's pose in ``qpos``, the pose the next step's collision detection uses.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from tendtree.sim.scene import BORE_PIECES, ENV, FAR_FROM_PART, PART, ROBOT, CellGeometry

#: A piece counts as reachable when the part's support comes this close to it [m]: far above
#: rounding, far below the bore's clearance.
REACH_M = 1e-5


class BoreContacts:
    """Switches the part's contacts with the bore pieces on and off, period by period.

    Args:
        model: the compiled cell (its bore pieces are named ``bore<k>``, ``mouth<k>``,
            ``chamfer<k>`` in the body ``holder``).
        geometry: the cell's geometry (part rims).
    """

    def __init__(self, model: mujoco.MjModel, geometry: CellGeometry) -> None:
        self._model = model
        holder = model.body("holder").id
        ids, normal, offset, top, reach = [], [], [], [], 0.0
        for g in range(model.ngeom):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            prefix = name.rstrip("0123456789")
            if model.geom_bodyid[g] != holder or prefix not in BORE_PIECES or prefix == name:
                continue
            flat = np.zeros(9)
            mujoco.mju_quat2Mat(flat, model.geom_quat[g])
            R = flat.reshape(3, 3)
            c, h = model.geom_pos[g], model.geom_size[g]
            ids.append(g)
            normal.append(R[:, 0])
            offset.append(float(R[:, 0] @ c) - h[0])  # the −x face
            top.append(float(c[2] + np.abs(R[2]) @ h))
            reach = max(reach, float(np.linalg.norm(c[:2])) + float(np.linalg.norm(h)))
        self._ids = np.array(ids, dtype=int)
        self._normal = np.array(normal).reshape(-1, 3)  # (k, 3) holder frame
        self._offset = np.array(offset)  # (k,)
        self._top = np.array(top)  # (k,)
        self._pieces_radius = reach  # every piece lies within this of the holder's axis [m]
        self._pieces_top = float(self._top.max()) if ids else 0.0
        self._rims = np.array(geometry.part_rims)  # (r, 2): height, radius
        self._part_size = float(np.max(np.hypot(self._rims[:, 0], self._rims[:, 1])))
        R_h = np.zeros(9)
        mujoco.mju_quat2Mat(R_h, model.body_quat[holder])
        self._holder_R = R_h.reshape(3, 3)  # the holder is a static child of the world
        self._holder_p = model.body_pos[holder].copy()
        self._part_qpos = model.jnt_qposadr[model.joint("part_free").id]
        self._reachable = np.ones(len(ids), bool)
        self.reset()

    def reset(self) -> None:
        """Every piece collides with the part (always correct; the next update narrows it)."""
        self._set(np.ones(len(self._ids), bool))

    def reachable(self) -> np.ndarray:
        """Which pieces (in model order) the part may touch in the coming step (a copy)."""
        return self._reachable.copy()

    def update(self, data: mujoco.MjData) -> None:
        """Narrow the part's contacts to the pieces it can reach at ``data.qpos``."""
        if not len(self._ids):
            return
        qp = data.qpos[self._part_qpos : self._part_qpos + 7]
        w, x, y, z = qp[3:].tolist()
        s = 1.0 / (w * w + x * x + y * y + z * z)
        axis = np.array(
            [2 * (x * z + w * y) * s, 2 * (y * z - w * x) * s, 1 - 2 * (x * x + y * y) * s]
        )
        # the part's bottom centre and axis in the holder frame
        p = (qp[:3] - self._holder_p) @ self._holder_R
        a = axis @ self._holder_R
        px, py, pz = p.tolist()
        if (
            math.hypot(px, py) > self._pieces_radius + self._part_size
            or pz > self._pieces_top + self._part_size
        ):
            return  # out of reach of every piece: any choice is exact, keep the last one
        na = self._normal @ a  # (k,)
        lateral = np.sqrt(np.maximum(1.0 - na * na, 0.0))
        base = self._normal @ p
        support = np.max(
            base + np.outer(self._rims[:, 0], na) + np.outer(self._rims[:, 1], lateral), axis=0
        )
        az = float(a[2])
        lowest = pz + float(
            np.min(self._rims[:, 0] * az - self._rims[:, 1] * math.sqrt(max(1.0 - az * az, 0.0)))
        )
        reachable = (support > self._offset - REACH_M) & (lowest < self._top + REACH_M)
        if not np.array_equal(reachable, self._reachable):
            self._set(reachable)

    def _set(self, reachable: np.ndarray) -> None:
        m = self._model
        m.geom_contype[self._ids] = np.where(reachable, ENV, FAR_FROM_PART)
        m.geom_conaffinity[self._ids] = np.where(reachable, ROBOT | PART, ROBOT)
        self._reachable = reachable
