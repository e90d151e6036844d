"""Sample efficiency of RRRL training: learning curves over seeds, and SB3's DQN beside them.

For each seed, :func:`tendtree.experiments.train.train_policy` trains for ``--episodes`` in the
simulated cell (the default cell unless ``--cell``); the per-episode training success gives
the learning curve (running rate over 20 episodes; mean and min-max band over the seeds), and
the greedy policy is then evaluated on ``--eval`` fresh searches per group (uncertainty 2-4 mm
and ``--wide`` 4-5 mm, seed 12345, never a training seed).

``--state``, ``--radius-d-mm`` and ``--offset-mm`` choose the search (state layout, region D,
training base-error range; the evaluation groups stay 2-4 mm and 4-5 mm). ``--workers 2`` runs
two seeds at a time (separate processes; each run is seeded, so the figures do not depend on it).

``--sb3`` trains Stable-Baselines3's DQN (no prioritized replay, no double Q; the optional
``bench`` extra: ``pip install -e ".[bench]"``) on the same environment with the same state
normaliser, hyper-parameters (replay 20 000, batch 64, γ 0.5, lr, target sync, learning start,
ε schedule) and the same env-step budget as the mean of our runs, and evaluates it the same
way. Our learner starts from the paper's (``paper_dqn_config``: prioritized replay, one update
per step), not from ``tendtree train``'s default; ``--dqn KEY=VALUE`` changes a field of its
:class:`DQNConfig` (a lever to try:
``per_alpha=0`` uniform replay, ``double_q=false``, ``n_step=3``, ``updates_per_step=2``).
``--demo-episodes K`` first records K searches of the bore-aware demonstrator
(:mod:`tendtree.sim.oracle_demos`) into the replay buffer (DQfD); their env steps count in the
budget (``env_steps`` of a row includes them, and SB3 gets the same total), so compare
``--episodes 90 --demo-episodes 10`` with ``--episodes 100``.

This script prints and writes JSON and a PNG; it never asserts. Run it niced on a shared
machine: the figures are success rates, not timings.

Usage::

    python benchmarks/train_efficiency.py [--seeds 0,1,2,3,4] [--episodes 100] [--eval 50]
        [--sb3] [--dqn epsilon_decay_steps=600] [--state wrench+lateral] [--radius-d-mm 7]
        [--offset-mm 2 5] [--demo-episodes 10] [--workers 2] [--out DIR]
    python benchmarks/train_efficiency.py --compare [LABEL=]DIR ... --out DIR
"""

from __future__ import annotations

import argparse
import functools
import json
import multiprocessing
import os
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from tendtree.experiments.train import (  # noqa: E402
    CURVE_WINDOW,
    UNCERTAINTY_MM,
    paper_dqn_config,
    train_policy,
)
from tendtree.sim.config import CellConfig  # noqa: E402
from tendtree.sim.insertion_env import InsertionEnv, InsertionEnvConfig  # noqa: E402
from tendtree.skills.config_io import from_dict, to_dict  # noqa: E402
from tendtree.skills.rrrl import DQNConfig, Policy  # noqa: E402
from tendtree.skills.rrrl.insertion import RRRLConfig  # noqa: E402
from tendtree.skills.rrrl.trainer import torch_single_thread  # noqa: E402

EVAL_SEED = 12345
WIDE_MM = (4.0, 5.0)


def running(flags: list[bool]) -> list[float]:
    """Running success rate over the last CURVE_WINDOW episodes."""
    f = np.asarray(flags, float)
    return [float(f[max(0, i + 1 - CURVE_WINDOW) : i + 1].mean()) for i in range(len(f))]


def search_config(args: argparse.Namespace, cell: CellConfig) -> RRRLConfig:
    """The search the runs train: the default one, or ``--state`` / ``--radius-d-mm``."""
    default = RRRLConfig()
    return RRRLConfig(
        bore_depth_m=cell.hole.depth_mm * 1e-3,
        state_layout=args.state or default.state_layout,
        radius_d_m=(args.radius_d_mm or 1e3 * default.radius_d_m) * 1e-3,
    )


def env_config(args: argparse.Namespace) -> InsertionEnvConfig:
    """The training env: the 2-4 mm group unless ``--offset-mm``."""
    return InsertionEnvConfig(offset_mm=tuple(args.offset_mm or UNCERTAINTY_MM))


def evaluate(act: Any, rrrl: RRRLConfig, cell: CellConfig, offset_mm: Any, trials: int) -> float:
    """Greedy success rate of ``act(raw_state) -> action`` on ``trials`` fresh searches."""
    env = InsertionEnv(cell, rrrl, InsertionEnvConfig(offset_mm=tuple(offset_mm)))
    ok = 0
    with torch_single_thread():
        obs, _ = env.reset(seed=EVAL_SEED)
        for i in range(trials):
            if i:
                obs, _ = env.reset()
            while True:
                obs, _, term, trunc, info = env.step(act(obs.astype(np.float64)))
                if term or trunc:
                    ok += int(info["success"])
                    break
    return ok / trials


def run_ours(
    seed: int, args: argparse.Namespace, cell: CellConfig, dqn: DQNConfig, out: Path
) -> dict[str, Any]:
    t0 = time.perf_counter()
    rep = train_policy(
        episodes=args.episodes,
        seed=seed,
        cell=cell,
        rrrl=search_config(args, cell),
        env_config=env_config(args),
        dqn=dqn,
        out=out / f"s{seed}.pt",
        demo_episodes=args.demo_episodes,
    )
    wall = time.perf_counter() - t0
    assert rep.checkpoint is not None
    pol = Policy.from_file(rep.checkpoint)
    rrrl = RRRLConfig.from_checkpoint(pol.checkpoint)
    row = {
        "learner": "tendtree",
        "seed": seed,
        "env_steps": rep.summary["env_steps"] + rep.summary.get("demo_env_steps", 0),
        "demo_env_steps": rep.summary.get("demo_env_steps", 0),
        "demo_success": rep.summary.get("demo_success", 0),
        "train_wall_s": wall,
        "curve": running(rep.success),
        "greedy_uncertainty": evaluate(pol.act, rrrl, cell, UNCERTAINTY_MM, args.eval),
    }
    if args.wide:
        row["greedy_wide"] = evaluate(pol.act, rrrl, cell, WIDE_MM, args.eval)
    return row


def run_sb3(seed: int, steps: int, args: argparse.Namespace, cell: CellConfig) -> dict[str, Any]:
    import gymnasium as gym
    from stable_baselines3 import DQN

    rrrl = search_config(args, cell)
    norm = rrrl.normaliser
    dqn = paper_dqn_config()

    class Normalised(gym.ObservationWrapper):  # the same state scaling as our learner
        def __init__(self, env: gym.Env) -> None:
            super().__init__(env)
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, (rrrl.state_size,), np.float32)

        def observation(self, obs: np.ndarray) -> np.ndarray:
            return np.asarray(norm(obs), np.float32)

        def step(self, action: Any) -> Any:  # records each episode's success for the curve
            obs, r, term, trunc, info = super().step(action)
            if term or trunc:
                flags.append(bool(info["success"]))
            return obs, r, term, trunc, info

    flags: list[bool] = []
    env = gym.wrappers.TimeLimit(Normalised(InsertionEnv(cell, rrrl, env_config(args))), rrrl.k_max)
    model = DQN(
        "MlpPolicy",
        env,
        learning_rate=dqn.lr,
        buffer_size=dqn.buffer_size,
        learning_starts=dqn.learning_starts,
        batch_size=dqn.batch_size,
        gamma=dqn.gamma,
        train_freq=1,
        gradient_steps=dqn.updates_per_step,
        target_update_interval=dqn.target_sync_steps,
        exploration_fraction=min(1.0, dqn.epsilon_decay_steps / steps),
        exploration_initial_eps=dqn.epsilon_start,
        exploration_final_eps=dqn.epsilon_end,
        max_grad_norm=dqn.max_grad_norm,
        policy_kwargs={"net_arch": list(dqn.hidden_sizes)},
        seed=seed,
        device="cpu",
    )
    t0 = time.perf_counter()
    with torch_single_thread():
        model.learn(total_timesteps=steps)
    wall = time.perf_counter() - t0

    def act(w: np.ndarray) -> int:
        a, _ = model.predict(np.asarray(norm(w), np.float32), deterministic=True)
        return int(a)

    row = {
        "learner": "sb3-dqn",
        "seed": seed,
        "env_steps": steps,
        "train_wall_s": wall,
        "curve": running(flags),
        "greedy_uncertainty": evaluate(act, rrrl, cell, UNCERTAINTY_MM, args.eval),
    }
    if args.wide:
        row["greedy_wide"] = evaluate(act, rrrl, cell, WIDE_MM, args.eval)
    return row


def plot(runs: dict[str, list[dict[str, Any]]], path: Path) -> None:
    """Learning curves (mean and min-max band over seeds) of each learner of each run.

    ``runs`` maps a label to a run's rows. SB3 runs a fixed step budget, so its seeds end after
    different numbers of episodes: a curve stops at the shortest seed.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=100)
    for label, rows in runs.items():
        for learner in ("tendtree", "sb3-dqn"):
            curves = [r["curve"] for r in rows if r["learner"] == learner and r.get("curve")]
            if not curves:
                continue
            n = min(len(c) for c in curves)
            c = np.array([c[:n] for c in curves])
            x = np.arange(1, n + 1)
            name = label if learner == "tendtree" else f"{label}: SB3 DQN"
            line = ax.plot(x, c.mean(0), label=f"{name} (mean of {len(c)})")[0]
            ax.fill_between(x, c.min(0), c.max(0), alpha=0.15, color=line.get_color())
    ax.set_xlabel("training episode")
    ax.set_ylabel(f"training success (last {CURVE_WINDOW})")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(loc="lower right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def compare(dirs: list[str], out: Path) -> None:
    """Table and curves of finished runs (``LABEL=DIR`` or ``DIR``), without training."""
    runs: dict[str, list[dict[str, Any]]] = {}
    for item in dirs:
        label, _, d = item.rpartition("=")
        doc = json.loads((Path(d) / "train_efficiency.json").read_text())
        runs[label or Path(d).name] = doc["rows"]
    for label, rows in runs.items():
        for learner in ("tendtree", "sb3-dqn"):
            g = {r["seed"]: r["greedy_uncertainty"] for r in rows if r["learner"] == learner}
            if g:
                per_seed = " ".join(f"{g[k]:.2f}" for k in sorted(g))
                mean = np.mean(list(g.values()))
                print(f"{label} [{learner}]: greedy 2-4 mm per seed {per_seed}, mean {mean:.3f}")
    out.mkdir(parents=True, exist_ok=True)
    plot(runs, out / "train_efficiency_compare.png")
    print(f"curves in {out}/train_efficiency_compare.png")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", default="0,1,2,3,4")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--eval", type=int, default=50, help="greedy trials per group")
    p.add_argument("--wide", action="store_true", help="also evaluate at 4-5 mm")
    p.add_argument("--sb3", action="store_true", help="Stable-Baselines3 DQN beside ours")
    p.add_argument("--dqn", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--cell", help="cell TOML")
    p.add_argument("--state", choices=("wrench", "wrench+lateral"), help="state layout")
    p.add_argument("--radius-d-mm", type=float, help="region D [mm] (default 5)")
    p.add_argument("--offset-mm", type=float, nargs=2, help="training |δP| range [mm]")
    p.add_argument("--demo-episodes", type=int, default=0, help="demonstrations first (DQfD)")
    p.add_argument("--workers", type=int, default=1, choices=(1, 2), help="seeds at a time")
    p.add_argument("--out", default="train_efficiency_out")
    p.add_argument(
        "--compare", nargs="+", metavar="[LABEL=]DIR", help="no training: table and curves of runs"
    )
    args = p.parse_args()
    if args.compare:
        compare(args.compare, Path(args.out))
        return
    cell = CellConfig.load(args.cell) if args.cell else CellConfig()
    changes = {}
    for kv in args.dqn:
        k, v = kv.split("=", 1)
        changes[k] = json.loads(v)
    dqn = from_dict(DQNConfig, to_dict(paper_dqn_config()) | changes)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = [int(s) for s in args.seeds.split(",")]
    rows = []
    ctx = multiprocessing.get_context("spawn")  # a fresh interpreter per worker: no forked MuJoCo
    with ctx.Pool(args.workers) as pool:
        ours = functools.partial(run_ours, args=args, cell=cell, dqn=dqn, out=out)
        for r in pool.imap(ours, seeds):
            rows.append(r)
            print(
                f"tendtree seed {r['seed']}: {r['env_steps']} steps, greedy "
                f"{r['greedy_uncertainty']:.2f}"
                + (f", wide {r['greedy_wide']:.2f}" if args.wide else ""),
                flush=True,
            )
        steps = int(np.mean([r["env_steps"] for r in rows]))
        sb3 = functools.partial(run_sb3, steps=steps, args=args, cell=cell)
        for r in pool.imap(sb3, seeds if args.sb3 else []):
            rows.append(r)
            s = r["seed"]
            print(
                f"sb3-dqn seed {s}: {steps} steps, greedy {r['greedy_uncertainty']:.2f}"
                + (f", wide {r['greedy_wide']:.2f}" if args.wide else ""),
                flush=True,
            )
    for learner in ("tendtree", "sb3-dqn"):
        g = [r["greedy_uncertainty"] for r in rows if r["learner"] == learner]
        if g:
            print(
                f"{learner}: greedy success 2-4 mm after {args.episodes} episodes "
                f"(~{steps} env steps): mean {np.mean(g):.3f}, min {min(g):.2f}, max {max(g):.2f}"
                f" over {len(g)} seeds ({args.eval} trials each)"
            )
    doc = {
        "episodes": args.episodes,
        "demo_episodes": args.demo_episodes,
        "eval_trials": args.eval,
        "dqn": to_dict(dqn),
        "rrrl": to_dict(search_config(args, cell)),
        "env": to_dict(env_config(args)),
        "rows": rows,
    }
    (out / "train_efficiency.json").write_text(json.dumps(doc, indent=1))
    plot({"ours": rows}, out / "train_efficiency.png")
    print(f"outputs in {out}/ (train_efficiency.json, train_efficiency.png)")


if __name__ == "__main__":
    main()
