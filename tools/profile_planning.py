"""Profile of one planning-evaluation job: where a closed-loop walk's time goes.

    python tools/profile_planning.py [--robot conny] [--method kinematic] [--targets 10]

Runs the report's worker (``report.planning._walks``) on the jobs of one robot and method in
this process under cProfile (building the planners and settling the walker is not profiled) and
prints the 25 most expensive functions by their own time and by cumulative time.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import time

from stepcast.predict.kinematic import KinematicPredictor
from stepcast.report.planning import METHODS, _walks, planning_jobs
from stepcast.sim.robots import load_robot


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="conny")
    parser.add_argument("--method", default="kinematic", choices=("kinematic", "naive"))
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--targets", type=int, default=10)
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    kinematic = KinematicPredictor(load_robot(args.robot).gait)
    predictors = {args.robot: {"learned": kinematic, "kinematic": kinematic}}
    wanted = METHODS[1] if args.method == "kinematic" else METHODS[2]
    jobs = [j for j in planning_jobs(predictors, args.targets, args.seed) if j[1] == wanted]
    profile = cProfile.Profile()
    start = time.perf_counter()
    profile.enable()
    rows = [row for job in jobs for row in _walks(job)]
    profile.disable()
    wall = time.perf_counter() - start
    steps = sum(int(r["steps"]) for r in rows)
    print(f"{len(rows)} walks, {steps} steps, {wall:.2f} s under the profiler")
    stats = pstats.Stats(profile)
    stats.sort_stats("tottime").print_stats(25)
    stats.sort_stats("cumulative").print_stats(25)


if __name__ == "__main__":
    main()
