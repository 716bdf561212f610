"""The team optimum at product size: makespan, proven bound, gap and seconds of ``solve_team``.

For each problem (``product:N:SEED`` for ``generate_product(N, SEED)``, or a problem name such
as ``salbp/mitchell``) with HRC data from :func:`with_hrc`, beside the fatigued human, and each
time limit, one ``solve_team`` call (``--method``, default ``auto``): the best wanted makespan
found, the proven lower bound, the gap ``(makespan - bound) / makespan``, whether it is proven
optimal, and the wall seconds. Run it under ``nice -n 19`` on a shared machine and state the
load beside the numbers (the limits are wall-clock; CP-SAT uses 2 workers).

Usage::

    HRC_ASP_DATA=DIR python scripts/benchmarks/bench_team_solver.py
        [--problems product:12:0 ... salbp/mitchell salbp/gunther] [--limits 60 150]
        [--method auto] [--json FILE]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
import zlib

import numpy as np

from hrc_asp.problem.io import load_problem
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.parts import RobotSpec
from hrc_asp.problem.product import generate_product
from hrc_asp.solver.team import solve_team

PROBLEMS = ("product:12:0", "product:16:0", "product:20:0", "product:30:0", "product:40:0",
            "salbp/mitchell", "salbp/gunther")


def with_hrc(problem: AssemblyProblem, seed: int = 0) -> AssemblyProblem:
    """``problem`` with robot and ergonomic data drawn for it: the robot 1.1-1.8 times the
    human's time per task, a quarter of the tasks beyond it, a robot tool change half the
    human's, ergonomic loads 0.1-0.6, the fatigued human (the one place to switch to a
    documented derivation)."""
    rng = np.random.default_rng([seed, zlib.crc32(problem.name.encode())])
    n = problem.n_tasks
    factors = rng.uniform(1.1, 1.8, n)
    loads = rng.uniform(0.1, 0.6, n)
    cannot = sorted(int(problem.task_ids[a]) for a in rng.choice(n, round(0.25 * n),
                                                                 replace=False))
    tasks = tuple(dataclasses.replace(t, robot_time=round(t.base_time * float(f), 1),
                                      ergonomic_load=round(float(load), 2))
                  for t, f, load in zip(problem.tasks, factors, loads, strict=True))
    robot = RobotSpec(tool_change_time=round(0.5 * problem.tool_change_time, 1),
                      cannot_do=tuple(cannot))
    return problem.replace(tasks=tasks, robot=robot, human=(("model", "fatigued"),))


def problem_from(spec: str) -> AssemblyProblem:
    """``product:N:SEED`` or a problem name/file, with :func:`with_hrc`'s data."""
    if spec.startswith("product:"):
        _, n, seed = spec.split(":")
        return with_hrc(generate_product(int(n), int(seed)))
    return with_hrc(load_problem(spec))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", nargs="+", default=list(PROBLEMS))
    parser.add_argument("--limits", nargs="+", type=float, default=[60.0, 150.0])
    parser.add_argument("--method", default="auto")
    parser.add_argument("--human", default="fatigued")
    parser.add_argument("--json", default=None, help="also append each row to this file")
    args = parser.parse_args()
    print(f"{'problem':<16}{'tasks':>6}{'limit':>7}{'makespan':>10}{'bound':>9}{'gap %':>8}"
          f"{'proven':>8}{'wall s':>8}", flush=True)
    for spec in args.problems:
        problem = problem_from(spec)
        for limit in args.limits:
            start = time.perf_counter()
            found = solve_team(problem, args.human, time_limit=limit, method=args.method)
            wall = time.perf_counter() - start
            gap = None if found.makespan is None else \
                (found.makespan - found.lower_bound) / found.makespan
            row = {"problem": spec, "tasks": problem.n_tasks, "limit": limit,
                   "method": args.method, "human": args.human, "makespan": found.makespan,
                   "lower_bound": found.lower_bound, "gap": gap, "optimal": found.optimal,
                   "wall_s": round(wall, 2)}
            makespan = "-" if found.makespan is None else f"{found.makespan:.2f}"
            shown = "-" if gap is None else f"{100 * gap:.1f}"
            print(f"{spec:<16}{problem.n_tasks:>6}{limit:>7g}{makespan:>10}"
                  f"{found.lower_bound:>9.2f}{shown:>8}{found.optimal!s:>8}{wall:>8.1f}",
                  flush=True)
            if args.json:
                with open(args.json, "a", encoding="utf-8") as out:
                    out.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
