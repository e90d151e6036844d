"""Trials per minute through each engine on this machine, and the engines' own overhead.

Reports, never asserts. Two jobs, each through ``local`` with 1 worker (in process), ``local``
with K workers and ``ray`` (a Ray instance started here with K CPUs, or ``--address``):

- the bench: N trials of one leaf and group with the cell's oracle skill (what a real run
  costs per trial);
- an empty trial (returns its spec), run twice (``--empty`` and 10x as many): the difference
  gives what the engine itself costs per trial (dispatch, result, the streamed and synced row),
  the figure that says where adding machines stops paying; the rest is its start-up.

Without ``--address`` a one-node Ray head with K CPUs is started on 127.0.0.1 (``ray start
--head --block``, its own auth token) and stopped at the end.

The ratios in one run compare the engines on the same machine under the same load::

    python benchmarks/engine_throughput.py --trials 6 --workers 2
"""

from __future__ import annotations

import argparse
import os
import secrets
import socket
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any


class EmptyTrial:
    """A trial that does nothing: the engine's own cost per trial."""

    def prepare(self, context: Any) -> None:
        return None

    def __call__(self, prepared: Any, spec: Any) -> dict[str, Any]:
        return {"key": spec["key"], "x": spec["x"]}


def timed(run: Any) -> tuple[float, Any]:
    t0 = time.perf_counter()
    out = run()
    return time.perf_counter() - t0, out


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=6, help="bench trials per engine")
    p.add_argument("--empty", type=int, default=20, help="empty trials (and 10x as many)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--insertion", default="none")
    p.add_argument("--group", default="perfect")
    p.add_argument("--address", default=None, help="a Ray cluster (default: start one here)")
    a = p.parse_args()
    head = None
    if a.address is None:
        head, a.address = start_head(a.workers)
    try:
        run(a)
    finally:
        if head is not None:
            subprocess.run(["ray", "stop", "--force"], capture_output=True, timeout=120)
            head.terminate()
            head.wait(timeout=60)


def start_head(cpus: int) -> tuple[subprocess.Popen[bytes], str]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    if "RAY_AUTH_TOKEN_PATH" not in os.environ:
        token = Path(tempfile.mkdtemp()) / "auth_token"
        token.write_text(secrets.token_hex(32))
        os.environ["RAY_AUTH_TOKEN_PATH"] = str(token)
    log = Path(tempfile.mkdtemp()) / "ray_start.log"
    cmd = ["ray", "start", "--head", "--block", "--node-ip-address", "127.0.0.1"]
    cmd += ["--port", str(port), "--num-cpus", str(cpus), "--disable-usage-stats"]
    with open(log, "w") as f:
        head = subprocess.Popen([*cmd, "--include-dashboard=false"], stdout=f, stderr=f)
    while "Ray runtime started" not in log.read_text():
        if head.poll() is not None:
            raise SystemExit(log.read_text())
        time.sleep(0.5)
    return head, f"127.0.0.1:{port}"


def run(a: argparse.Namespace) -> None:
    from tendtree.experiments.bench import run_bench
    from tendtree.experiments.engine import make_engine, run_job
    from tendtree.experiments.trial_store import TrialStore
    from tendtree.sim.cell import SimCell
    from tendtree.sim.config import CellConfig
    from tendtree.sim.oracle import oracle_skill

    engines = {
        "local, 1 worker": lambda: make_engine("local", workers=1),
        f"local, {a.workers} workers": lambda: make_engine("local", workers=a.workers),
        f"ray, {a.workers} CPUs": lambda: make_engine("ray", address=a.address),
    }
    cfg = CellConfig()
    skill = oracle_skill(SimCell(cfg))
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")
    print(
        f"{'engine':<20} {'bench trials/min':>17} {'s/trial':>8} {'x first':>8} "
        f"{'engine s/trial':>15} {'start-up s':>11}"
    )
    base = None
    for name, make in engines.items():
        wall, res = timed(
            lambda make=make: run_bench(
                skill,
                cfg,
                insertions=[a.insertion],
                groups=[a.group],
                trials=a.trials,
                engine=make(),
            )
        )
        walls = []
        for n in (a.empty, 10 * a.empty):
            specs = [{"key": f"e{i}", "x": i} for i in range(n)]
            with tempfile.TemporaryDirectory() as d:
                store = TrialStore(d, "bench", {})
                w, _ = timed(
                    lambda make=make, store=store, specs=specs: run_job(
                        EmptyTrial(), {}, specs, make(), store=store
                    )
                )
            walls.append(w)
        per = (walls[1] - walls[0]) / (9 * a.empty)
        startup = walls[0] - a.empty * per
        rate = 60.0 * len(res) / wall
        base = base or rate
        print(
            f"{name:<20} {rate:17.1f} {wall / len(res):8.2f} {rate / base:8.2f} "
            f"{per * 1e3:12.2f} ms {startup:11.2f}"
        )
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
