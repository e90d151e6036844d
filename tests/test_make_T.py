"""make_T: a fresh, writable transform each call, the identity where R or p is left out."""

from __future__ import annotations

import numpy as np

from tendtree.skills.transforms import make_T, rot_z


def test_make_T_builds_a_new_writable_transform_each_call():
    a = make_T()
    assert np.array_equal(a, np.eye(4)) and a.flags.writeable
    a[:3, 3] = 1.0  # changing one leaves the next untouched
    b = make_T(p=[0.1, -0.2, 0.3])
    assert b is not a and np.array_equal(b[:3, :3], np.eye(3))
    assert np.array_equal(b[:, 3], [0.1, -0.2, 0.3, 1.0]) and np.array_equal(b[3], [0, 0, 0, 1])
    R = rot_z(0.4)
    c = make_T(R)
    assert np.array_equal(c[:3, :3], R) and np.array_equal(c[:3, 3], np.zeros(3))
    assert np.array_equal(make_T(), np.eye(4))
