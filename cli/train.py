"""``tendtree train``: train an RRRL insertion policy in the simulated cell."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from tendtree.behaviours.rrrl_insert import FORCE_LIMIT_N
from tendtree.cli import options
from tendtree.cli.common import Progress, add_json_arg, write_json
from tendtree.cli.scale import TrialProgress, add_engine_args, add_resume_arg, engine_of
from tendtree.experiments.train import (
    DEFAULT_DEMO_EPISODES,
    DEFAULT_EPISODES,
    DEFAULT_SEED,
    PERFECT_MM,
    UNCERTAINTY_MM,
    default_dqn_config,
    evaluate_policy,
    fine_tune_dqn_config,
    train_policy,
)
from tendtree.sim.config import CellConfig
from tendtree.sim.insertion_env import InsertionEnvConfig
from tendtree.skills.errors import TendtreeError
from tendtree.skills.rrrl import DQNConfig, EpisodeStats, Policy
from tendtree.skills.rrrl.insertion import RRRLConfig
from tendtree.skills.rrrl.state import STATE_LAYOUTS


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train",
        help="train an RRRL insertion policy in the simulated cell",
        description="Train the RRRL policy (double DQN; by default uniform replay, 2 updates "
        f"per env step and {DEFAULT_DEMO_EPISODES} demonstration searches first) on insertions "
        "from 2-4 mm off the bore, save a checkpoint with its metadata and a learning-curve PNG "
        "beside it. The paper's learner: --per-alpha 0.6 --updates-per-step 1 "
        "--demo-episodes 0. The shipped policy is reproduced by the command in "
        "tendtree.skills.rrrl.shipped.SHIPPED_COMMAND.",
    )
    p.add_argument(
        "--episodes",
        type=options.integer(1, 100_000),
        default=DEFAULT_EPISODES,
        metavar="M",
        help=f"training episodes (default {DEFAULT_EPISODES}, the paper's M)",
    )
    p.add_argument(
        "--seed",
        type=options.seed,
        default=DEFAULT_SEED,
        metavar="S",
        help=f"seed of the run (default {DEFAULT_SEED})",
    )
    p.add_argument(
        "--cell", metavar="F", help="cell configuration TOML (default: the default cell)"
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--out",
        metavar="PATH",
        default=None,
        help="checkpoint to write (default rrrl_policy.pt); the curve goes to FILE.png. The "
        "shipped policy is skills/rrrl/data/rrrl_default.pt: --out there rewrites it. "
        f"A sweep: its output folder (default {SWEEP_OUT})",
    )
    add_resume_arg(where)
    p.add_argument(
        "--randomise",
        action="store_true",
        help="domain randomisation: a new cell drawn from the population ranges "
        "(tendtree.sim.population) every 10 episodes; --cell supplies the other keys. The "
        "checkpoint records the ranges",
    )
    p.add_argument(
        "--state",
        choices=tuple(STATE_LAYOUTS),
        default=None,
        help="the policy's state layout: 'wrench' (the paper's 6-D wrench, default) or "
        "'wrench+lateral' (plus the TCP's lateral displacement since the search's start, "
        "scaled by D); recorded in the checkpoint",
    )
    p.add_argument(
        "--radius-d-mm",
        type=options.number(0.5, 50.0),
        default=None,
        metavar="D",
        help="radius D of the α-guard region [mm] (default 5); recorded in the checkpoint",
    )
    p.add_argument(
        "--offset-mm",
        type=options.number(0.0, 10.0),
        nargs=2,
        default=None,
        metavar=("LO", "HI"),
        help="range of the training base error |δP| [mm] (default 2 4, the paper's group)",
    )
    p.add_argument(
        "--per-alpha",
        type=options.number(0.0, 1.0),
        default=None,
        metavar="A",
        help="replay prioritisation exponent α: 0 uniform replay (default), 0.6 the paper's "
        "proportional prioritized replay",
    )
    p.add_argument(
        "--updates-per-step",
        type=options.integer(1, 16),
        default=None,
        metavar="C1",
        help="gradient updates per env step (default 2; the paper's learner 1)",
    )
    p.add_argument(
        "--demo-episodes",
        type=options.integer(0, 1000),
        default=None,
        metavar="K",
        help=f"searches of a demonstrator that knows the bore's true pose, put into the replay "
        f"buffer before training (default {DEFAULT_DEMO_EPISODES}, 0 with --init; simulation "
        "only: a robot has no such truth)",
    )
    p.add_argument(
        "--force-limit-n",
        type=options.number(1.0, 100.0),
        default=None,
        metavar="F",
        help="the search's contact-force ceiling during training [N] (default 50, never reached "
        f"by the 10 N actions; the RRRL leaf executes with {FORCE_LIMIT_N:g}); recorded in the "
        "checkpoint",
    )
    p.add_argument(
        "--init",
        metavar="CHECKPOINT",
        help="fine-tune this policy instead of starting from random weights (low "
        "exploration; its action set, amplitude, D and k_max are kept)",
    )
    p.add_argument(
        "--robot",
        choices=("sim", "ursim", "ur"),
        help="learn by exploration on a robot with the self-resetting training tree instead of "
        "the simulated environment: 'sim' (SimRobot in the --cell cell), 'ursim' (ur_rtde "
        "and the simulated controller), 'ur' (a UR5e: --config ur.toml and --skill DIR, the "
        "backend's force and speed limits on). The part is seated first with the tending "
        "tree; --out is checkpointed every episode and an existing --out is resumed",
    )
    p.add_argument("--config", metavar="UR_TOML", help="--robot ur: the backend's configuration")
    p.add_argument("--skill", metavar="DIR", help="--robot ur: the taught skill of the cell")
    p.add_argument(
        "--eval",
        type=options.integer(0, options.MAX_TRIALS),
        default=None,
        metavar="N",
        help="afterwards, evaluate the greedy policy in N trials per group "
        f"(uncertainty and perfect; default 0). A sweep: N uncertainty trials per run "
        f"(default {SWEEP_EVAL})",
    )
    sweep = p.add_argument_group(
        "sweeps",
        "with --seeds or --grid: one run per (grid point, seed) through the engine, a summary "
        "table (greedy success mean/min/max over the seeds) and learning curves over seeds",
    )
    sweep.add_argument(
        "--seeds",
        type=options.seed_list,
        metavar="LIST",
        help="training seeds, e.g. 0-9 or 0,3,7 (default: --seed)",
    )
    sweep.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="NAME=V1,V2",
        help="learner hyper-parameter values to sweep (repeatable), e.g. lr=1e-3,3e-4",
    )
    add_engine_args(sweep, "training runs")
    add_json_arg(p)
    p.set_defaults(func=run)


#: Output folder and evaluation trials of a sweep unless given.
SWEEP_OUT = "train_sweep"
SWEEP_EVAL = 20


def run(args: argparse.Namespace) -> int:
    search = [o for o, v in (("--state", args.state), ("--radius-d-mm", args.radius_d_mm),
                             ("--offset-mm", args.offset_mm), ("--per-alpha", args.per_alpha),
                             ("--updates-per-step", args.updates_per_step),
                             ("--force-limit-n", args.force_limit_n)) if v is not None]  # fmt: skip
    if args.demo_episodes is not None and args.robot:
        raise TendtreeError(
            "--demo-episodes needs the simulator's truth (the bore's true pose), which a robot "
            "run does not have; it applies to training in the simulated environment"
        )
    if args.demo_episodes is not None:
        search.append("--demo-episodes")
    if search and (args.seeds or args.grid or args.resume or args.robot):
        raise TendtreeError(
            f"{', '.join(search)} apply to one training run in the simulated environment"
            + (" (a sweep sets learner values with --grid NAME=V1,V2)" if args.grid else "")
        )
    if args.seeds or args.grid or args.resume:
        given = [o for o, v in (("--robot", args.robot), ("--init", args.init),
                                ("--randomise", args.randomise)) if v]  # fmt: skip
        if given:
            raise TendtreeError(f"{', '.join(given)} do(es) not apply to sweeps (--seeds, --grid)")
        return run_sweep(args)
    if args.engine != "local" or args.address or args.workers != 1:
        raise TendtreeError("--engine, --address and --workers apply to sweeps (--seeds, --grid)")
    args.out = _checked(options.output_file, args.out or "rrrl_policy.pt")
    args.eval = args.eval or 0
    if args.robot is not None:
        if args.randomise or args.eval:
            raise TendtreeError(
                "--randomise and --eval train and evaluate in the simulated environment; "
                "they do not apply to --robot"
            )
        return run_exploration(args)
    if args.config or args.skill:
        raise TendtreeError("--config and --skill are for --robot ur")
    return run_one(args)


def _checked(kind: Any, text: str) -> Path:
    try:
        return Path(kind(text))
    except argparse.ArgumentTypeError as e:
        raise TendtreeError(f"--out: {e}") from None


def run_sweep(args: argparse.Namespace) -> int:
    """``--seeds``/``--grid``: the runs through the engine, the summary and the curves."""
    import sys
    import time

    from tendtree.experiments import train_sweep
    from tendtree.experiments.engine import run_job
    from tendtree.experiments.trial_store import TrialStore

    cell = CellConfig.load(args.cell) if args.cell else CellConfig()
    out = _checked(options.output_dir, str(args.resume or args.out or SWEEP_OUT))
    seeds = args.seeds or [args.seed]
    points = train_sweep.grid_points([train_sweep.grid_axis(g) for g in args.grid])
    n_eval = SWEEP_EVAL if args.eval is None else args.eval
    specs = train_sweep.sweep_specs(
        seeds, points, episodes=args.episodes, eval_trials=n_eval, cell=cell
    )
    store = TrialStore(
        out,
        "train",
        {"seeds": seeds, "grid": points, "episodes": args.episodes, "eval": n_eval},
        resume=args.resume is not None,
    )
    engine = engine_of(args)
    print(f"{len(specs)} training runs ({len(points)} grid point(s) x {len(seeds)} seed(s))")
    bar = TrialProgress("train")
    t0 = time.perf_counter()  # wall clock: reported only
    rows = run_job(train_sweep.SweepTrials(), {}, specs, engine, store=store, on_result=bar)
    wall = time.perf_counter() - t0
    bar.close(f"{len(rows)} runs in {wall:.0f} s")
    doc = train_sweep.write_outputs(
        rows,
        out,
        {
            "rows": rows,
            "episodes": args.episodes,
            "eval_trials": n_eval,
            "engine": args.engine,
            "workers": args.workers,
            "finished_before": bar.before,
            "wall_time_s": wall,
        },
    )
    sys.stdout.write(train_sweep.markdown(doc["summary"]))
    print(f"outputs in {out}/ (summary.md, sweep.json, curves.json, curves.png, trials.jsonl)")
    write_json(args.json, doc)
    return 0


def run_one(args: argparse.Namespace) -> int:
    cell = CellConfig.load(args.cell) if args.cell else CellConfig()
    progress = Progress("train", args.episodes)
    successes: list[bool] = []

    def on_episode(i: int, stats: EpisodeStats) -> None:
        successes.append(stats.success)
        tail = successes[-20:]
        progress.update(
            i + 1,
            f"episode {i + 1}/{args.episodes} success(last 20) "
            f"{100 * sum(tail) / len(tail):3.0f}% eps {stats.epsilon:.2f}",
        )

    env_config = InsertionEnvConfig(randomise=bool(args.randomise))
    if args.offset_mm is not None:
        env_config = env_config.replace(offset_mm=tuple(args.offset_mm))
    rrrl = None
    default = RRRLConfig()
    if args.init and args.force_limit_n is not None:  # the policy fields are the checkpoint's
        rrrl = RRRLConfig.from_checkpoint(
            Policy.from_file(args.init).checkpoint,
            bore_depth_m=cell.hole.depth_mm * 1e-3,
            force_limit_n=args.force_limit_n,
        )
    if args.state is not None or args.radius_d_mm is not None or args.force_limit_n is not None:
        rrrl = (rrrl or RRRLConfig(bore_depth_m=cell.hole.depth_mm * 1e-3)).replace(
            state_layout=args.state or (rrrl or default).state_layout,
            radius_d_m=(args.radius_d_mm or 1e3 * (rrrl or default).radius_d_m) * 1e-3,
            force_limit_n=args.force_limit_n or default.force_limit_n,
        )
    report = train_policy(
        episodes=args.episodes,
        seed=args.seed,
        cell=cell,
        rrrl=rrrl,
        env_config=env_config,
        out=Path(args.out),
        on_episode=on_episode,
        init=args.init,
        dqn=_learner(args),
        demo_episodes=(
            args.demo_episodes
            if args.demo_episodes is not None
            else (0 if args.init else DEFAULT_DEMO_EPISODES)
        ),
        command=_command_line(),
    )
    progress.close(
        f"{report.episodes} episodes in {report.wall_s:.0f} s, success(last 20) "
        f"{100 * report.final_success_rate:.0f}% -> {report.checkpoint}"
    )
    summary = report.to_json()
    if args.eval > 0:
        summary["evaluation"] = {}
        for group, offset in (("uncertainty", UNCERTAINTY_MM), ("perfect", PERFECT_MM)):
            ev = evaluate_policy(report.checkpoint, trials=args.eval, offset_mm=offset, cell=cell)
            summary["evaluation"][group] = ev.to_json()
            print(
                f"{group}: {ev.successes}/{ev.trials} seated, max holder force "
                f"{max(ev.max_force_n):.1f} N"
            )
    write_json(args.json, summary)
    return 0


def _learner(args: argparse.Namespace) -> DQNConfig | None:
    """The learner with --per-alpha/--updates-per-step applied, or None for train_policy's."""
    given = {"per_alpha": args.per_alpha, "updates_per_step": args.updates_per_step}
    changes = {k: v for k, v in given.items() if v is not None}
    if not changes:
        return None
    if args.init:
        base = fine_tune_dqn_config(Policy.from_file(args.init).checkpoint.hidden_sizes)
    else:
        base = default_dqn_config()
    return base.replace(**changes)


def _command_line() -> str:
    """The command as typed (``tendtree train ...``), recorded in the checkpoint."""
    import shlex
    import sys

    return "tendtree " + shlex.join(sys.argv[1:])


def run_exploration(args: argparse.Namespace) -> int:
    """``--robot``: the learning-by-exploration tree on a robot."""
    from tendtree.experiments.explore import (
        explore,
        explore_in_sim,
        explore_via_ursim,
        make_session,
    )
    from tendtree.skills.errors import TendtreeError
    from tendtree.trees.exploration_training import ExplorationConfig

    cfg = ExplorationConfig(episodes=args.episodes, seed=args.seed)
    out = Path(args.out)
    print(
        f"learning by exploration on {args.robot}: {args.episodes} episodes, checkpoint {out}"
        + (" (resuming)" if out.exists() else "")
    )
    if args.robot == "ur":
        if not args.config or not args.skill:
            raise TendtreeError("--robot ur needs --config UR_TOML and --skill DIR")
        from tendtree.skills.taught_skill import load
        from tendtree.skills.ur.config import URConfig
        from tendtree.skills.ur.robot import URRobot

        skill, _, _ = load(args.skill)
        meta = skill.metadata
        depth = float(meta.get("bore_depth_m", meta.get("cell", {}).get("bore_depth_m", 0.02)))
        session = make_session(
            out, bore_depth_m=depth, episodes=args.episodes, seed=args.seed, init=args.init
        )
        with URRobot(URConfig.load(args.config)) as robot:
            res = explore(robot, skill, session, cfg)
    else:
        cell = CellConfig.load(args.cell) if args.cell else CellConfig()
        run_in = explore_in_sim if args.robot == "sim" else explore_via_ursim
        res = run_in(cell, out, cfg, init=args.init)
    print(
        f"{len(res.success)} episodes ({res.episodes_total} in the checkpoint), "
        f"{sum(res.success)} seated, {res.robot_time_s:.0f} s robot time, {res.wall_s:.0f} s "
        f"wall; {res.status}" + (f": {res.reason}" if res.reason else "")
    )
    write_json(args.json, res.to_json())
    return 0 if res.status == "SUCCESS" else 1
