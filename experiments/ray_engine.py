"""The Ray engine of :mod:`tendtree.experiments.engine` (``--engine ray [--address ADDR]``).

Each trial is one Ray task of one CPU running the same :func:`~tendtree.experiments.engine.
run_one` as the local workers, so a row does not depend on the engine. The job's context is put
in the object store once; the task receives it with its spec (plain data) and validates it again
where it runs. Ray's own retries are off (``max_retries=0``): a task whose worker died comes back
as a failure and :func:`~tendtree.experiments.engine.run_trials` retries it like a local one.
Every worker process gets ``MUJOCO_GL=egl`` through the job's ``runtime_env``.

Ray is an optional dependency (``pip install 'tendtree[ray]'``), imported when the engine
starts, with an error saying so when it is missing.
"""

from __future__ import annotations

import socket
from collections.abc import Mapping
from typing import Any

from tendtree.experiments.engine import Row, Spec, TrialFunction, failure_text, run_one
from tendtree.skills.errors import TendtreeError

#: Environment of every Ray worker of a job.
WORKER_ENV = {"MUJOCO_GL": "egl"}


def import_ray() -> Any:
    """The ``ray`` module, or TendtreeError saying how to install it."""
    try:
        import ray
    except ImportError as e:
        raise TendtreeError(
            f"--engine ray needs Ray ({e}); install it with pip install 'tendtree[ray]' "
            "(or pip install 'ray>=2.9'), on the machine that runs tendtree and on every "
            "worker of the cluster"
        ) from None
    return ray


def _task(
    fn: TrialFunction, context_id: str, context: Mapping[str, Any], spec: Spec
) -> tuple[Row | None, str]:
    try:
        return run_one(fn, context_id, context, spec), ""
    except Exception as e:  # the failure travels back as data, like a local worker's
        return None, failure_text(e)


def check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """Raise TendtreeError unless ``host:port`` accepts a TCP connection (ray.init would retry
    for minutes before it gives up on a wrong address)."""
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        raise TendtreeError(
            f"--address {address!r}: give the head's HOST:PORT (e.g. 10.0.0.5:6379)"
        )
    try:
        socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout_s).close()
    except OSError as e:
        raise TendtreeError(
            f"--engine ray: no Ray cluster at {address} ({e.strerror or e}); start one with "
            "'ray start --head' (docs/scale-out.md)"
        ) from None


class RayEngine:
    """Trials as Ray tasks on the cluster at ``address`` (None: a Ray instance started here,
    stopped at the end). Built before any work starts: an address that does not answer is
    refused then, before a bench teaches or writes anything."""

    def __init__(self, address: str | None = None) -> None:
        import_ray()  # before any work: a missing Ray is said at once
        if address:
            check_reachable(address)
        self.address = address
        self.slots = 1
        self._pending: dict[Any, int] = {}

    def start(self, fn: TrialFunction, context: Mapping[str, Any], context_id: str) -> None:
        ray = import_ray()
        self._ray = ray
        try:
            ray.init(
                address=self.address,
                runtime_env={"env_vars": dict(WORKER_ENV)},
                include_dashboard=False,
                log_to_driver=False,
                logging_level="warning",
                ignore_reinit_error=True,
            )
        except ConnectionError as e:
            raise TendtreeError(
                f"--engine ray: no Ray cluster at {self.address}: {e}; start one with "
                "'ray start --head' (docs/scale-out.md)"
            ) from None
        self.slots = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._remote = ray.remote(num_cpus=1, max_retries=0)(_task)
        self._fn, self._id, self._context = fn, context_id, ray.put(dict(context))

    def submit(self, index: int, spec: Spec) -> None:
        ref = self._remote.remote(self._fn, self._id, self._context, dict(spec))
        self._pending[ref] = index

    def wait(self) -> list[tuple[int, Row | None, str]]:
        ray = self._ray
        ready, _ = ray.wait(list(self._pending), num_returns=1)
        out: list[tuple[int, Row | None, str]] = []
        for ref in ready:
            index = self._pending.pop(ref)
            try:
                row, failure = ray.get(ref)
            except ray.exceptions.RayError as e:  # the worker died, the node went away
                row, failure = None, f"{type(e).__name__}: {str(e).splitlines()[0]}"
            out.append((index, row, failure))
        return out

    def close(self) -> None:
        ray = getattr(self, "_ray", None)
        if ray is None:
            return
        for ref in self._pending:
            ray.cancel(ref, force=True)
        self._pending.clear()
        ray.shutdown()
