"""Planner hit shares on more targets than the report's 100, to tell chance from difference.

    python tools/planning_hits.py [--robot ariane] [--targets 300] [--seed 3]
                                       [--models results/models] [--set NAME=VALUE ...]
                                       [--feedback [--gains JSON]] [--command-limit 0.6]

The learned model is the one `stepcast reproduce` fitted for the planner
(``results/models/<robot>-footprint.json``, the footprint target the planner needs); the
targets are drawn as in the report (0.5-2 m, any heading, either foot), from ``--seed``. Prints, per
method: hits, falls, other misses, steps, final error, and a 95 % Wilson interval of the hit share.
Seed 1 is the report's; seed 11 chose the planner's tolerances. ``--set`` changes a field of
``PlannerConfig`` for both planners, for instance ``--set pair_tolerance=0.03`` (lengths in m,
``place_yaw`` in degrees). ``--feedback`` walks the robot with the shipped trunk-attitude
feedback and plans with the model `stepcast reproduce` fitted on its feedback steps
(``<robot>-feedback-footprint.json``); ``--command-limit`` is the planners' largest |g|_1 (the
open loop's is 0.6; ``--feedback`` runs chose the feedback cap of ``reproduce``). ``--gains``
changes some of the shipped feedback fields, for instance ``'{"feedback_inward_share": 1}'``; the
learned model then has to be fitted on steps of that gait, so such runs usually take
``--methods "planner, kinematic model"``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from stepcast.engine import open_engine
from stepcast.gait.control import TUNED_FEEDBACK
from stepcast.plan.footstep_model import limit_for
from stepcast.plan.planner import PlannerConfig
from stepcast.predict import KinematicPredictor, load_model
from stepcast.report.planning import METHODS, evaluate_planning, summarise_planning
from stepcast.sim.robots import load_robot


def wilson(hits: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a share ``hits / n``."""
    p = hits / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="ariane")
    parser.add_argument("--targets", type=int, default=300)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--models", type=Path, default=Path("results/models"))
    parser.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE")
    parser.add_argument("--feedback", action="store_true")
    parser.add_argument(
        "--gains", type=json.loads, default={}, help="JSON: feedback fields to change"
    )
    parser.add_argument(
        "--command-limit", type=float, help="default: footstep_model.limit_for the robot's gait"
    )
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    args = parser.parse_args()
    fields = {f.name: f.type for f in dataclasses.fields(PlannerConfig)}
    changes = {}
    for item in args.set:
        name, _, value = item.partition("=")
        if name not in fields or not value:
            parser.error(
                f"--set {item!r}: expected NAME=VALUE with NAME one of {', '.join(fields)}"
            )
        try:
            changes[name] = int(value) if fields[name] in (int, "int") else float(value)
        except ValueError:
            parser.error(f"--set {item!r}: {value!r} is not a number")
        if name.endswith("_yaw"):
            changes[name] = math.radians(changes[name])  # given in degrees
    config = PlannerConfig(**changes)
    individual = load_robot(args.robot)
    name = f"{args.robot}-footprint.json"
    if args.gains and not args.feedback:
        parser.error("--gains changes the feedback: give --feedback too")
    if args.feedback:
        gains = {**TUNED_FEEDBACK, **args.gains}
        individual = dataclasses.replace(individual, gait=individual.gait.with_feedback(gains))
        name = f"{args.robot}-feedback-footprint.json"
    mine = {"kinematic": KinematicPredictor(individual.gait)}
    if any("learned" in method for method in args.methods):
        mine["learned"] = load_model(args.models / name, individual.gait)
    predictors = {args.robot: mine}
    limit = limit_for(individual.gait) if args.command_limit is None else args.command_limit
    start = time.perf_counter()
    with open_engine() as engine:
        rows = evaluate_planning(
            predictors,
            args.targets,
            args.seed,
            engine,
            config=config,
            individuals={args.robot: individual},
            methods=tuple(args.methods),
            command_limit=limit,
        )
    seconds = time.perf_counter() - start
    table = Table(
        title=f"{args.robot}{' with feedback' if args.feedback else ''}"
        f"{' ' + json.dumps(args.gains) if args.gains else ''}: {args.targets} "
        f"targets, seed {args.seed}, |g|_1 <= {limit:g}, {config} ({seconds:.0f} s)"
    )
    for column in ("method", "hits", "95 % interval", "falls", "other misses", "steps (mean)"):
        table.add_column(column)
    table.add_column("position mean / p95")
    for method, s in summarise_planning(rows)[args.robot].items():
        mine = [r for r in rows if r["method"] == method]
        hits = sum(r["hit"] for r in mine)
        lo, hi = wilson(hits, len(mine))
        table.add_row(
            method,
            f"{hits}/{len(mine)}",
            f"{100 * lo:.1f}-{100 * hi:.1f} %",
            str(s["falls"]),
            str(len(mine) - hits - s["falls"]),
            f"{np.mean([r['steps'] for r in mine]):.1f}",
            f"{s['position_mean_cm']:.2f} / {s['position_p95_cm']:.2f} cm",
        )
    Console(width=120).print(table)


if __name__ == "__main__":
    main()
