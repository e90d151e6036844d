"""What the RRRL leaf tests share: the robot holding the part above the believed DFP."""

from __future__ import annotations

import py_trees

from tendtree.behaviours import keys
from tendtree.sim.insertion_env import InsertionEnv
from tendtree.skills.scripted import move_tcp_linear


def start_above_dfp(offset_m: tuple[float, float], namespace: str, seed: int = 4) -> InsertionEnv:
    """An env reset with the bore ``offset_m`` from the believed DFP, the robot backed up to the
    pre-insertion pose, and the leaf's inputs (pre-insertion pose, DFP) set in ``namespace``."""
    env = InsertionEnv()
    env.reset(seed=seed, options={"offset_m": offset_m})
    env.controller.stop(env.robot)  # the env's own approach touched the holder: back up
    move_tcp_linear(env.robot, env.base_T_pre_insert, 0.3, settle=0.2)
    bb = py_trees.blackboard.Client(name="test", namespace=namespace)
    for key, value in ((keys.PRE_INSERT, env.base_T_pre_insert), (keys.BASE_T_DFP, env.base_T_dfp)):
        bb.register_key(key, access=py_trees.common.Access.WRITE)
        bb.set(key, value)
    return env
