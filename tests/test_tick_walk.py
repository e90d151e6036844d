"""The runner's tick walk has py_trees' semantics: on random trees with random leaf statuses and
pre-emptions, tick by tick, the same nodes visited in the same order with the same statuses, and
the same initialise/update/terminate calls, as py_trees' own generators."""

from __future__ import annotations

import random
from collections.abc import Callable
from typing import Any

import numpy as np
import py_trees
import pytest
from py_trees.behaviour import Behaviour
from py_trees.common import ParallelPolicy, Status

from tendtree.behaviours.force_guard import ForceGuard
from tendtree.trees import tick_walk

NS = "/tick_walk"
Log = list[tuple[str, ...]]


class _Leaf(Behaviour):
    """A leaf drawing its status from its own seeded stream; logs every lifecycle call."""

    def __init__(self, name: str, seed: int, log: Log) -> None:
        super().__init__(name=name)
        self.rng = random.Random(seed)
        self.log = log

    def initialise(self) -> None:
        self.log.append(("initialise", self.name))

    def update(self) -> Any:
        r = self.rng.random()
        status: Any
        if r < 0.01:
            status = "not a status"  # py_trees turns it into INVALID (and logs an error)
        else:
            status = (Status.RUNNING, Status.SUCCESS, Status.FAILURE)[int(r * 3) % 3]
        self.feedback_message = f"{self.name} {status}"
        self.log.append(("update", self.name, str(status)))
        return status

    def terminate(self, new_status: Status) -> None:
        self.log.append(("terminate", self.name, new_status.name))


class _Wrist:
    """Enough robot for a force guard: a wrench drawn from a seeded stream, and a clock."""

    def __init__(self, seed: int) -> None:
        self.rng = random.Random(seed)
        self.time = 0.0

    def wrench(self) -> np.ndarray:
        return np.array([self.rng.choice((0.0, 0.0, 0.0, 60.0)), 0.0, 0.0, 0.0, 0.0, 0.0])


def _build(spec_seed: int, log: Log, wrist_seed: int) -> Behaviour:
    """The same random tree for the same seeds: composites, decorators and leaves."""
    rng = random.Random(spec_seed)
    counter = iter(range(10_000))

    def leaf() -> Behaviour:
        k = next(counter)
        return _Leaf(f"leaf{k}", spec_seed * 1000 + k, log)

    def node(depth: int) -> Behaviour:
        k = next(counter)
        if depth >= 3 or rng.random() < 0.3:
            return leaf()
        kind = rng.choice(
            ["seq", "seq", "sel", "sel", "par", "dec", "guard", "oneshot", "eternal", "empty"]
        )
        if kind in ("seq", "sel", "par", "empty"):
            children = [node(depth + 1) for _ in range(rng.randint(1, 4))]
        if kind == "seq":
            memory = rng.random() < 0.5
            return py_trees.composites.Sequence(f"seq{k}", memory=memory, children=children)
        if kind == "sel":
            memory = rng.random() < 0.5
            return py_trees.composites.Selector(f"sel{k}", memory=memory, children=children)
        if kind == "empty":
            cls = rng.choice([py_trees.composites.Sequence, py_trees.composites.Selector])
            return cls(f"empty{k}", memory=rng.random() < 0.5, children=[])
        if kind == "par":
            policy = rng.choice(
                [
                    ParallelPolicy.SuccessOnAll(synchronise=rng.random() < 0.5),
                    ParallelPolicy.SuccessOnOne(),
                    ParallelPolicy.SuccessOnSelected(
                        children=children[: rng.randint(1, len(children))],
                        synchronise=rng.random() < 0.5,
                    ),
                ]
            )
            return py_trees.composites.Parallel(f"par{k}", policy=policy, children=children)
        child = node(depth + 1)
        if kind == "dec":
            dec = rng.choice(
                [
                    py_trees.decorators.Inverter,
                    py_trees.decorators.SuccessIsRunning,
                    py_trees.decorators.FailureIsSuccess,
                    py_trees.decorators.RunningIsFailure,
                    lambda name, child: py_trees.decorators.Repeat(name, child, num_success=2),
                    lambda name, child: py_trees.decorators.Retry(name, child, num_failures=2),
                ]
            )
            return dec(name=f"dec{k}", child=child)
        if kind == "guard":
            guard = ForceGuard(child, limit_n=50.0, name=f"guard{k}", namespace=NS)
            guard.setup(robot=_Wrist(spec_seed * 1000 + k))
            return guard
        if kind == "oneshot":
            return py_trees.decorators.OneShot(
                f"oneshot{k}", child, policy=py_trees.common.OneShotPolicy.ON_COMPLETION
            )
        cond_rng = random.Random(spec_seed * 1000 + k)
        return py_trees.decorators.EternalGuard(
            f"eternal{k}", child, condition=lambda: cond_rng.random() < 0.8
        )

    root = py_trees.composites.Sequence("root", memory=rng.random() < 0.5, children=[node(1)])
    root.add_child(node(1))
    return root


def _state(root: Behaviour) -> list[tuple[str, str, str]]:
    out = []
    for n in root.iterate():
        current = getattr(n, "current_child", None)
        out.append((n.name, n.status.name, current.name if current is not None else "-"))
    return out


def _run(seed: int, walk: Callable[[Behaviour, Callable[[Behaviour], None]], None]) -> list[Any]:
    log: Log = []
    root = _build(seed, log, wrist_seed=seed)
    preempt = random.Random(seed + 7)
    trace: list[Any] = []
    for t in range(60):
        visited: list[tuple[str, str]] = []
        walk(root, lambda n, seen=visited: seen.append((n.name, n.status.name)))
        trace.append((t, visited, list(log), _state(root)))
        log.clear()
        if preempt.random() < 0.1:  # pre-empted (a time-out, a higher priority)
            root.stop(Status.INVALID)
            trace.append((t, "stopped", list(log), _state(root)))
            log.clear()
    return trace


def _generators(root: Behaviour, visit: Callable[[Behaviour], None]) -> None:
    for n in root.tick():
        visit(n)


SEEDS = range(40)


@pytest.mark.parametrize("seed", SEEDS)
def test_the_walk_ticks_random_trees_as_py_trees_does(seed):
    expected = _run(seed, _generators)
    got = _run(seed, tick_walk.tick)
    for a, b in zip(expected, got, strict=True):
        assert a == b


def test_the_random_trees_reach_every_walker_and_every_status():
    kinds: set[str] = set()
    statuses: set[str] = set()
    for seed in SEEDS:
        for _, visited, *_ in _run(seed, _generators):
            if visited != "stopped":
                kinds |= {name.rstrip("0123456789") for name, _ in visited}
                statuses |= {status for _, status in visited}
    assert kinds >= {"root", "seq", "sel", "par", "dec", "guard", "oneshot", "eternal", "empty"}
    assert kinds >= {"leaf"}
    assert statuses == {"RUNNING", "SUCCESS", "FAILURE", "INVALID"}


def test_the_walk_visits_what_py_trees_yields_for_a_failing_guard():
    log: Log = []
    child = _Leaf("child", 1, log)
    guard = ForceGuard(child, limit_n=50.0, name="guard", namespace=NS)
    wrist = _Wrist(0)
    wrist.wrench = lambda: np.array([60.0, 0, 0, 0, 0, 0])  # type: ignore[method-assign]
    guard.setup(robot=wrist)
    visited: list[str] = []
    tick_walk.tick(guard, lambda n: visited.append(n.name))
    assert visited == ["guard"] and guard.status is Status.FAILURE
    assert log == []  # the child was never ticked


def test_with_debug_logging_the_tick_runs_through_py_trees(monkeypatch):
    calls: list[str] = []
    monkeypatch.setattr(py_trees.logging, "level", py_trees.logging.Level.DEBUG)
    monkeypatch.setattr(tick_walk, "_walk", lambda *a: calls.append("walk"))
    leaf = py_trees.behaviours.Success(name="ok")
    visited: list[str] = []
    tick_walk.tick(leaf, lambda n: visited.append(n.name))
    assert visited == ["ok"] and calls == [] and leaf.status is Status.SUCCESS
