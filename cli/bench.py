"""``tendtree bench``: the execution-phase comparison of the paper's Table II, the teaching
comparison of its Table I (``--teaching``) and its action-set comparison (``--actions``)."""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

from tendtree.behaviours.insertion_leaves import (
    default_insertions,
    insertion_chain,
    insertion_names,
)
from tendtree.cli import options
from tendtree.cli.common import (
    Progress,
    add_json_arg,
    add_policy_arg,
    add_population_seed_arg,
    checked_policy,
    load_cell,
    write_json,
)
from tendtree.cli.scale import TrialProgress, add_engine_args, add_resume_arg, engine_of
from tendtree.view.live import add_host_port_args

#: Trials per row of the execution bench, and per action set of ``--actions`` (the paper's).
TRIALS = 20
ACTION_TRIALS = 200
#: Seed of ``--actions`` unless ``--seed`` is given.
ACTION_SEED = 2021
#: The tasks ``--task`` benches.
TASKS = ("tending", "machine-tending")


def _groups() -> tuple[str, ...]:
    from tendtree.experiments.table2 import GROUPS

    return GROUPS


def _teaching_methods() -> list[str]:
    from tendtree.trees.teaching_methods import TEACHING_METHODS

    return list(TEACHING_METHODS)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench",
        help="success rate and contact force of the insertion leaves (Table II)",
        description="Teach once per teaching method (or load --skill), then tend N seeded "
        "trials per teaching method, insertion leaf and group: 'perfect' (holder "
        "where taught) and 'uncertainty' (holder displaced 2-4 mm in a random "
        "direction, unknown to the robot). Writes table.md, trials.csv, forces.png "
        "and bench.json to --out (and table1.md with --teaching). With --actions: "
        "the paper's action-set comparison with a random policy instead.",
    )
    p.add_argument(
        "--trials",
        type=options.integer(1, options.MAX_TRIALS),
        default=None,
        metavar="N",
        help=f"trials per row ({TRIALS}; with --actions: per action set, {ACTION_TRIALS})",
    )
    p.add_argument(
        "--seed",
        type=options.seed,
        default=None,
        metavar="S",
        help=f"bench and teaching seed (0; with --actions: {ACTION_SEED})",
    )
    p.add_argument("--cell", metavar="F", help="cell configuration TOML")
    p.add_argument(
        "--insertion",
        type=options.names(insertion_names, check=insertion_chain),
        default=list(default_insertions()),
        metavar="LIST",
        help=f"comma-separated insertion leaves ({','.join(insertion_names())}) or chains "
        "tried in turn ('rrrl+spiral': RRRL, then the spiral if it fails; 'rrrl+gentle-spiral': "
        f"then the force-bounded spiral); default {','.join(default_insertions())}",
    )
    p.add_argument(
        "--groups",
        type=options.names(_groups),
        default=list(_groups()),
        metavar="LIST",
        help="comma-separated groups (perfect,uncertainty)",
    )
    p.add_argument(
        "--offset-mm",
        nargs=2,
        type=options.number(0.0, 10.0),
        metavar=("LO", "HI"),
        help="the uncertainty group's holder displacement range (2 4: the paper's δP; 4 5: "
        "the ±5 mm base error of a mobile manipulator) [mm]",
    )
    add_engine_args(p)
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--out",
        type=options.output_dir,
        default="bench_out",
        metavar="DIR",
        help="output folder (bench_out); trials.jsonl and trials.csv grow as trials finish",
    )
    add_resume_arg(where)
    src = p.add_mutually_exclusive_group()
    src.add_argument("--skill", metavar="DIR", help="taught skill to use (default: teach once)")
    src.add_argument(
        "--teaching",
        type=options.names(_teaching_methods),
        metavar="LIST",
        help="comma-separated teaching methods to compare (ibvs, pendant, "
        "hand-guiding; default: ibvs); also writes Table I (table1.md)",
    )
    p.add_argument(
        "--log",
        type=options.output_dir,
        metavar="DIR",
        help="write one episode log per trial into DIR ('tendtree log replay' re-runs one)",
    )
    add_policy_arg(p)
    p.add_argument(
        "--view-trial",
        metavar="LABEL",
        help="serve the live web view of the trial LABEL (as its episode log is named, e.g. "
        "rrrl-uncertainty-003) while it runs; its STOP pre-empts that trial",
    )
    add_host_port_args(p, "view-")
    p.add_argument(
        "--population",
        type=options.integer(1, 10_000),
        metavar="N",
        help="bench N cells drawn from the documented cell ranges (tendtree.sim.population) "
        "instead of one cell, each with its oracle skill (the ideal teaching of that cell); "
        "--trials is then per cell and group (default 1)",
    )
    add_population_seed_arg(p, "seed of the drawn cells (0)")
    p.add_argument(
        "--cells",
        type=options.seed_list,
        metavar="LIST",
        help="--population: bench only these cells of the drawn population, e.g. 3,17 or 0-9 "
        "(each keeps its index, seeds and displacements: the same trials as in the whole "
        "population's bench)",
    )
    p.add_argument(
        "--actions",
        action="store_true",
        help="compare the action sets instead: random policy, 20 steps, 10 N",
    )
    p.add_argument(
        "--task",
        choices=TASKS,
        default="tending",
        help="tending (Table II) or machine-tending: input tray, insert in A, extract, insert "
        "in B, extract, output tray, each holder displaced 2-4 mm (the two-station example "
        "cell unless --cell), every step judged by ground truth",
    )
    add_json_arg(p)
    p.set_defaults(func=run)


def _offset_range(args: argparse.Namespace) -> tuple[float, float]:
    """``--offset-mm LO HI`` checked (ConfigError names the range), or the paper's δP."""
    from tendtree.experiments.bench import OFFSET_RANGE_MM, check_offset_range

    return check_offset_range(args.offset_mm or OFFSET_RANGE_MM)


def _offset_record(rng: tuple[float, float]) -> dict[str, Any]:
    """The range as a run option and a bench.json entry; the default is not written, so a run
    started before the option existed still resumes."""
    from tendtree.experiments.bench import OFFSET_RANGE_MM

    return {} if rng == tuple(OFFSET_RANGE_MM) else {"offset_range_mm": list(rng)}


def run(args: argparse.Namespace) -> int:
    if args.offset_mm and (args.task == "machine-tending" or args.actions):
        from tendtree.skills.errors import TendtreeError

        raise TendtreeError(
            "--offset-mm sets the displacement of the tending bench's uncertainty group: it "
            "does not apply to --task machine-tending (each holder 2-4 mm) or --actions"
        )
    if args.cells and args.population is None:
        from tendtree.skills.errors import TendtreeError

        raise TendtreeError("--cells selects cells of a --population")
    if args.task == "machine-tending":
        return run_machine_tending(args)
    if args.actions:
        return run_actions(args)
    if args.population is not None:
        return run_population(args)
    return run_execution(args)


def run_machine_tending(args: argparse.Namespace) -> int:
    """``--task machine-tending``: the five-step task, one row, every step by ground truth."""
    from tendtree.experiments.machine_tending import (
        bench_row,
        example_cell,
        run_machine_tending_bench,
    )
    from tendtree.experiments.trial_store import TrialStore
    from tendtree.skills.config_io import to_dict
    from tendtree.skills.errors import TendtreeError
    from tendtree.skills.jsonio import json_native

    if args.skill or args.teaching or args.log or args.actions or args.population is not None:
        raise TendtreeError(
            "--task machine-tending uses the oracle skill of each station: --skill, "
            "--teaching, --log, --actions and --population do not apply"
        )
    leaves = ["rrrl"] if args.insertion == list(default_insertions()) else args.insertion
    if len(leaves) != 1:
        raise TendtreeError("--task machine-tending takes one --insertion leaf")
    insertion = leaves[0]
    trials = TRIALS if args.trials is None else args.trials
    seed = 0 if args.seed is None else args.seed
    cfg = load_cell(argparse.Namespace(cell=args.cell, seed=None)) if args.cell else example_cell()
    if not cfg.station:
        raise TendtreeError("--task machine-tending needs a cell with a [[station]] (see --help)")
    engine = engine_of(args)
    workers = args.workers
    out = Path(args.resume or args.out)
    store = TrialStore(
        out,
        "bench",
        {
            "task": "machine-tending",
            "trials": trials,
            "seed": seed,
            "insertion": insertion,
            "cell": json_native(to_dict(cfg)),
        },
        resume=args.resume is not None,
    )
    print(
        f"machine tending, {trials} episodes (seeds {seed}-{seed + trials - 1}), insertion "
        f"{insertion}, oracle skills of stations A and {cfg.station[0].name}"
    )
    out.mkdir(parents=True, exist_ok=True)
    record = out / "episodes.jsonl"
    if args.resume is None:
        record.write_text("")

    def keep(r: Any) -> None:  # one line per episode as it ends: a partial run keeps its record
        with record.open("a") as f:
            f.write(json.dumps(json_native(r.summary())) + "\n")

    bar = TrialProgress("bench")
    t0 = time.perf_counter()  # wall clock: reported only
    results = run_machine_tending_bench(
        trials,
        cell_cfg=cfg,
        seed=seed,
        insertion=insertion,
        on_result=bar,
        on_episode=keep,
        engine=engine,
        store=store,
    )
    wall = time.perf_counter() - t0
    bar.close(f"{len(results)} episodes in {wall:.0f} s")
    row = bench_row(results, insertion) | {
        "wall_s": wall,
        "wall_per_episode_s": wall / max(len(results), 1) * workers,
        "workers": workers,
        "engine": args.engine,
        "finished_before": bar.before,
        "seed": seed,
    }
    print(f"  episodes with every step correct  {row['successes']}/{row['trials']}")
    for name, n in row["steps"].items():
        print(f"  {name:<32}  {n}/{row['trials']}")
    print(f"  max holder force per insertion    {row['max_force_n']:.1f} N")
    print(f"  mean episode                      {row['mean_episode_time_s']:.1f} s (robot clock)")
    for r in results:
        if not r.success:
            bad = [f"{n}: {t or 'node failed'}" for n, t in r.truth.items() if not r.steps[n]]
            print(f"  seed {r.seed}: {bad[0] if bad else r.reason} ({r.reason})", file=sys.stderr)
    summary = {"rows": [row], "episodes": [r.summary() for r in results]}
    write_json(str(out / "bench.json"), summary)
    write_json(args.json, summary)
    return 0


def run_population(args: argparse.Namespace) -> int:
    """``--population N``: every leaf on N drawn cells, oracle skill per cell."""
    from tendtree.experiments.bench_report import write_outputs
    from tendtree.experiments.population_bench import (
        ORACLE,
        cells_behind,
        cells_report,
        run_population_bench,
        worst_cells,
    )
    from tendtree.experiments.stats import wilson_interval
    from tendtree.experiments.trial_store import TrialStore
    from tendtree.sim.population import draw_cells, ranges_summary
    from tendtree.skills.config_io import to_dict
    from tendtree.skills.errors import TendtreeError
    from tendtree.skills.jsonio import json_native

    if args.skill or args.teaching or args.log or args.view_trial:
        raise TendtreeError(
            "--population uses the oracle skill of each drawn cell: --skill, --teaching, "
            "--log and --view-trial do not apply"
        )
    trials = 1 if args.trials is None else args.trials
    seed = 0 if args.seed is None else args.seed
    base = load_cell(argparse.Namespace(cell=args.cell, seed=None))
    n_cells = len(args.cells) if args.cells else args.population
    n_trials = n_cells * trials * len(args.insertion) * len(args.groups)
    if n_trials > options.MAX_TRIALS:
        raise TendtreeError(f"{n_trials} trials in all; at most {options.MAX_TRIALS}")
    cells = draw_cells(args.population, args.population_seed, base)
    offsets = _offset_range(args)
    policy = checked_policy(args.policy, args.insertion)
    out = Path(args.resume or args.out)
    store = TrialStore(
        out,
        "bench",
        {
            "population": args.population,
            "population_seed": args.population_seed,
            "trials": trials,
            "seed": seed,
            "insertion": list(args.insertion),
            "groups": list(args.groups),
            "cell": json_native(to_dict(base)),
            "policy": policy,
        }
        | _offset_record(offsets)
        | ({"cells": args.cells} if args.cells else {}),
        resume=args.resume is not None,
    )
    engine = engine_of(args)
    print(
        f"population of {len(cells)} cells (population seed {args.population_seed}"
        + (f"; benching cells {args.cells}" if args.cells else "")
        + "), "
        f"teaching: {ORACLE} skill per cell (no teaching run), {trials} trial(s) per cell "
        f"and group, bench seed {seed}"
    )
    bar = TrialProgress("bench")
    t0 = time.perf_counter()  # wall clock: reported only
    results = run_population_bench(
        cells,
        insertions=args.insertion,
        groups=args.groups,
        trials=trials,
        seed=seed,
        on_result=bar,
        policy=policy,
        engine=engine,
        store=store,
        offset_range_mm=offsets,
        only=args.cells,
    )
    wall = time.perf_counter() - t0
    bar.close(f"{len(results)} trials in {wall:.0f} s")
    from tendtree.experiments.bench_report import summarize

    report = cells_report(cells, summarize(results))
    summary = write_outputs(
        results,
        out,
        args.json,
        extra={
            "population": {
                "cells": len(cells),
                "population_seed": args.population_seed,
                "ranges": ranges_summary(),
                "teaching": ORACLE,
            }
            | ({"cells_benched": args.cells} if args.cells else {}),
            "trials_per_cell": trials,
            "seed": seed,
            "engine": args.engine,
            "workers": args.workers,
            "finished_before": bar.before,
            "wall_time_s": wall,
            "cells": report,
        }
        | _offset_record(offsets),
    )
    print(
        f"{'insertion':<10} {'group':<12} {'success':>9} {'95 % Wilson':>15} "
        f"{'max F':>7} {'p95 F':>7} {'t ins':>7}"
    )
    for row in summary["rows"]:
        lo, hi = wilson_interval(row["successes"], row["trials"])
        t = row["mean_insert_time_s"]
        print(
            f"{row['insertion']:<10} {row['group']:<12} {row['successes']:>4}/{row['trials']:<4} "
            f"[{100 * lo:5.1f}, {100 * hi:5.1f}] % {row['max_force_n']:6.1f}N "
            f"{row['p95_force_n']:6.1f}N " + (f"{t:6.2f}s" if t is not None else "     -")
        )
    for ins in args.insertion:
        worst = worst_cells(report, ins, top=3)
        text = ", ".join(f"cell {c} {k}/{n} ({f:.1f} N)" for c, k, n, f in worst)
        print(f"worst cells for {ins}: {text}")
    if "rrrl" in args.insertion and "spiral" in args.insertion:
        behind = cells_behind(report, "rrrl", "spiral")
        print(f"cells where rrrl seated fewer parts than spiral: {behind or 'none'}")
    print_failures(results)
    print(f"outputs in {out}/ (table.md, trials.csv, trials.jsonl, forces.png, bench.json)")
    return 0


def run_actions(args: argparse.Namespace) -> int:
    """``--actions``: the paper's action-set comparison, next to its figures."""
    from tendtree.experiments.action_sets import PAPER_RATES, compare_action_sets, format_table

    trials = ACTION_TRIALS if args.trials is None else args.trials
    seed = ACTION_SEED if args.seed is None else args.seed
    cfg = load_cell(argparse.Namespace(cell=args.cell, seed=None))
    n_sets = len(PAPER_RATES)
    bar = Progress("actions", 1.0)
    done = [0]

    def tick(_name: str, _i: int, _ok: bool) -> None:
        done[0] += 1
        bar.update(done[0] / (n_sets * trials), f"{done[0]}/{n_sets * trials} trials")

    t0 = time.perf_counter()  # wall clock: reported only
    results = compare_action_sets(
        trials=trials, steps=20, amplitude=10.0, seed=seed, cell=cfg, on_trial=tick
    )
    wall = time.perf_counter() - t0
    bar.close(f"{n_sets * trials} trials in {wall:.0f} s")
    print(
        f"random policy, {trials} trials per set, 20 steps, 10 N, seed {seed} "
        "(paper: 200 trials; 32 %, 60 %, 69 %)"
    )
    print(format_table(results))
    write_json(
        args.json,
        {
            "action_sets": [r.to_dict() for r in results],
            "trials": trials,
            "steps": 20,
            "amplitude_n": 10.0,
            "seed": seed,
            "wall_time_s": wall,
        },
    )
    return 0


def teach_report(method: str, res: Any) -> str:
    """One line on a teaching run: time, contact force, DFP error (or why it failed)."""
    m = res.metrics
    if not res.success:
        return f"  {method:<13} FAILED: {res.run.reason}"
    return (
        f"  {method:<13} teaching time {m['teach_time_s']:6.1f} s   max contact force "
        f"{m['max_contact_force_n']:6.2f} N   DFP error {m['dfp_error_mm']:.2f} mm"
    )


def observer(args: argparse.Namespace) -> Any:
    """The trials' observer factory of ``--log`` and ``--view-trial`` (None: neither)."""
    from tendtree.episodes.observe import bench_trial_log

    log_dir = str(Path(args.log).resolve()) if args.log else None
    if args.view_trial:
        from tendtree.view.bench_view import bench_trial_view
        from tendtree.view.live import require_server

        require_server()
        return functools.partial(
            bench_trial_view, args.view_trial, args.view_host, args.view_port, log_dir
        )
    return functools.partial(bench_trial_log, log_dir) if log_dir else None


def run_execution(args: argparse.Namespace) -> int:
    """The execution bench (Table II), with Table I for ``--teaching``."""
    from tendtree.experiments import table1
    from tendtree.experiments.bench import run_bench, teach_skills
    from tendtree.experiments.bench_report import write_outputs
    from tendtree.experiments.table2 import markdown_table
    from tendtree.experiments.trial_store import TrialStore
    from tendtree.skills.config_io import to_dict
    from tendtree.skills.errors import TendtreeError
    from tendtree.skills.jsonio import json_native

    trials = TRIALS if args.trials is None else args.trials
    seed = 0 if args.seed is None else args.seed
    offsets = _offset_range(args)  # before teaching: a bad range is said at once
    cfg = load_cell(argparse.Namespace(cell=args.cell, seed=None))
    out = Path(args.resume or args.out)
    engine = engine_of(args)  # before teaching: a bad --address is said at once
    policy = checked_policy(args.policy, args.insertion)  # and a bad --policy
    extra: dict[str, Any] = {}
    table1_rows = None
    if args.skill:
        from tendtree.cli.common import load_cell_for_skill
        from tendtree.skills.taught_skill import load

        meta = load(args.skill)[0].metadata
        cfg = load_cell_for_skill(argparse.Namespace(cell=args.cell, seed=None), meta, args.skill)
        skills: dict[str, Any] = {"skill": args.skill}
        extra["skill"] = args.skill
    else:
        methods = args.teaching or ["ibvs"]
        print(f"teaching in the simulated cell (seed {seed}): {', '.join(methods)}")
        skills, runs = teach_skills(
            cfg,
            methods,
            seed,
            out / "skills",
            on_taught=lambda k, r: print(teach_report(k, r), flush=True),
        )
        failed = [m for m in methods if m not in skills]
        if failed:
            print(
                f"teaching failed for {', '.join(failed)}: no tending rows for them",
                file=sys.stderr,
            )
        if args.teaching:
            table1_rows = [table1.row(m["method"], [m]) for m in runs]
            table1.write(table1_rows, runs, out)
            extra["table1"] = table1_rows
        if not skills:
            raise TendtreeError("teaching failed for every method: nothing to tend")
        extra["teaching"] = list(skills)
        extra["skills"] = {k: str(v) for k, v in skills.items()}
    n_trials = trials * len(args.insertion) * len(args.groups) * max(1, len(skills))
    if n_trials > options.MAX_TRIALS:
        raise TendtreeError(
            f"{n_trials} trials in all (--trials {trials} per row); at most {options.MAX_TRIALS}"
        )
    store = TrialStore(
        out,
        "bench",
        {
            "trials": trials,
            "seed": seed,
            "insertion": list(args.insertion),
            "groups": list(args.groups),
            "skill": str(Path(args.skill).resolve()) if args.skill else None,
            "teaching": None if args.skill else list(skills),
            "cell": json_native(to_dict(cfg)),
            "policy": policy,
        }
        | _offset_record(offsets),
        resume=args.resume is not None,
    )
    bar = TrialProgress("bench")
    t0 = time.perf_counter()  # wall clock: reported only
    results = run_bench(
        skills,
        cfg,
        insertions=args.insertion,
        groups=args.groups,
        trials=trials,
        seed=seed,
        observe=observer(args),
        on_result=bar,
        policy=policy,
        engine=engine,
        store=store,
        offset_range_mm=offsets,
    )
    wall = time.perf_counter() - t0
    bar.close(f"{len(results)} trials in {wall:.0f} s")
    summary = write_outputs(
        results,
        out,
        args.json,
        extra={
            "trials": trials,
            "seed": seed,
            "engine": args.engine,
            "finished_before": bar.before,
            "workers": args.workers,
            "wall_time_s": wall,
            **extra,
        }
        | _offset_record(offsets)
        | ({"episode_logs": str(args.log)} if args.log else {}),
    )
    if table1_rows is not None:
        print("\nTable I: teaching (one seeded run per method)")
        sys.stdout.write(table1.to_markdown(table1_rows))
        print()
    print("Table II: execution")
    sys.stdout.write(markdown_table(summary["rows"]))
    print_failures(results)
    names = "table.md, trials.csv, trials.jsonl, forces.png, bench.json, run.json" + (
        ", table1.md" if table1_rows is not None else ""
    )
    print(f"outputs in {out}/ ({names})" + (f"; episode logs in {args.log}/" if args.log else ""))
    never = [r for _, r in results if not math.isfinite(r.insert_time_s)]
    if len(never) == len(results):
        reason = Counter(r.reason for r in never).most_common(1)[0][0]
        raise TendtreeError(
            f"no trial reached the insertion (the skill cannot be executed in this cell?): "
            f"{reason or 'no reason given'}"
        )
    return 0


def print_failures(results: list[tuple[Any, Any]], top: int = 3) -> None:
    """The most common failure reasons of each row (every reason is in trials.csv)."""
    rows: dict[tuple[str, str, str], Counter[str]] = {}
    for task, res in results:
        if not res.success:
            key = (task.teaching, task.insertion, task.group)
            rows.setdefault(key, Counter())[res.reason or "judged a failure by the cell"] += 1
    if not rows:
        return
    print("Failures (most common reasons per row; all in trials.csv):")
    for (teaching, ins, grp), reasons in rows.items():
        print(f"  {teaching} / {ins} / {grp}:")
        for reason, n in reasons.most_common(top):
            print(f"    {n:4d} x {reason[:160]}")
