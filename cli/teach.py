"""``tendtree teach``: teach the cell's task in simulation and report the figures of merit."""

from __future__ import annotations

import argparse
import sys

from tendtree.cli import options
from tendtree.cli.common import Progress, add_cell_args, add_json_arg, load_cell, write_json
from tendtree.episodes.observe import add_observe_args, observe
from tendtree.view.live import LiveView, add_view_args

#: Robot-clock budget of a teaching episode [s].
TIMEOUT_S = 240.0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "teach",
        help="teach by demonstration in the simulated cell (IBVS following)",
        description="The simulated demonstrator carries the part into the holder; the robot "
        "follows it by IBVS, records the trajectory and computes the desired final "
        "pose. Writes the taught skill to --out.",
    )
    p.add_argument(
        "--out",
        type=options.skill_dir_out,
        required=True,
        metavar="DIR",
        help="folder for the taught skill (new, empty, or a skill to replace)",
    )
    add_cell_args(p)
    add_json_arg(p)
    p.add_argument(
        "--occlude",
        nargs=2,
        type=options.number(0.0, 3600.0),
        metavar=("START", "DURATION"),
        help="hide the marker from the camera START s into the demonstration for DURATION s",
    )
    p.add_argument(
        "--correct-residual",
        action="store_true",
        help="remove IBVS's residual at RF2 from the DFP (beyond the paper's eq. 3)",
    )
    p.add_argument(
        "--law",
        choices=("feedforward", "proportional"),
        default="feedforward",
        help="the IBVS law: 'feedforward' tracks a moving part (the target's motion fed "
        "forward), 'proportional' is v = -λ L⁺ e alone (lags by v/λ)",
    )
    p.add_argument(
        "--station",
        metavar="NAME",
        help="the station whose bore the part is carried into (a [[station]] of the cell, "
        "or 'A', its [holder]; default A); the skill records it",
    )
    add_observe_args(p)
    add_view_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tendtree.behaviours.ibvs_follow import IbvsFollowConfig
    from tendtree.episodes.replay import teach_run_spec
    from tendtree.experiments.teach_sim import teach_in_sim
    from tendtree.sim.layout import station
    from tendtree.trees.teaching import TeachingConfig

    cfg = load_cell(args)
    st = station(cfg, args.station).name if args.station is not None else None  # known, or refused
    occlude = (float(args.occlude[0]), float(args.occlude[1])) if args.occlude else None
    spec = teach_run_spec(
        cfg,
        timeout_s=TIMEOUT_S,
        occlude=occlude,
        correct_residual=args.correct_residual,
        law=args.law,
        station=st,
    )
    bar = Progress("teach", 1.0)
    tick = bar.tick_hook()

    with observe(args, spec, "teach") as obs, LiveView.from_args(args, "teach") as view:
        res = teach_in_sim(
            cfg,
            out_dir=args.out,
            post_tick=[tick, *obs.hooks, *view.hooks],
            timeout_s=TIMEOUT_S,
            config=TeachingConfig(
                correct_residual=args.correct_residual, follow=IbvsFollowConfig(law=args.law)
            ),
            occlude=occlude,
            station=st,
        )
        bar.close("ok" if res.success else "FAILED")
        obs.close(res.run, res.metrics)
        view.close(res.run)
    m = res.metrics
    if res.success:
        where = f" (station {st})" if st is not None else ""
        print(f"taught skill written to {m.get('skill_dir', args.out)}{where}")
        contact = (
            f"{m['max_contact_force_n']:.2f} N (holder {m['max_holder_force_n']:.2f} N, "
            f"robot {m['max_robot_contact_force_n']:.2f} N)"
        )
        rows = [
            ("teaching time", f"{m['teach_time_s']:.1f} s"),
            ("DFP error", f"{m['dfp_error_mm']:.3f} mm, {m['dfp_error_deg']:.3f} deg"),
            ("max contact force", contact),
            ("wrist reading (incl. inertia)", f"{m['max_wrist_reading_n']:.2f} N"),
            ("IBVS final error", f"{m['ibvs_final_error_px']:.3f} px RMS"),
            ("recorded samples", f"{m['samples']}"),
            (
                "feedback to the person",
                ", ".join(f"{msg!r} at {t:.1f} s" for t, msg in m.get("feedback", [])) or "none",
            ),
            ("collision-free", "yes" if m["collision_free"] else "NO"),
            ("within joint limits", "yes" if m["within_limits"] else "NO"),
        ]
        w = max(len(r[0]) for r in rows)
        for k, v in rows:
            print(f"  {k:<{w}}  {v}")
    else:
        print(f"teaching failed: {res.run.reason}", file=sys.stderr)
    write_json(
        args.json,
        m
        | {"cell": cfg.to_dict(), "station": st or "A", "failure_reason": res.run.reason}
        | ({"episode_log": str(obs.episode_dir)} if obs.episode_dir else {}),
    )
    return 0 if res.success else 1
