"""The team optimum at product size: makespan, proven bound, gap and seconds of ``solve_team``.

For each problem (``product:N:SEED`` for ``generate_product(N, SEED)``, or a problem name
such as ``salbp/mitchell``) with the derived HRC data of ``NAME+hrc``, beside the fatigued
human, and each time limit, one ``solve_team`` call (``--method``, default ``auto``): the
best wanted makespan found, the proven lower bound, the gap ``(makespan - bound) /
makespan``, whether it is proven optimal, and the wall seconds. Run it under ``nice -n 19``
on a shared machine and state the load beside the numbers (the limits are wall-clock;
CP-SAT uses 2 workers).

Usage::

    HRC_ASP_DATA=DIR python scripts/benchmarks/bench_team_solver.py
        [--problems product:12:0 ... salbp/mitchell salbp/gunther] [--limits 60 150]
        [--method auto] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import time

from hrc_asp.problem.hrc_data import HRC_SUFFIX, derive_hrc
from hrc_asp.problem.io import load_problem
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.product import generate_product
from hrc_asp.solver.team import solve_team

PROBLEMS = ("product:12:0", "product:16:0", "product:20:0", "product:30:0", "product:40:0",
            "salbp/mitchell", "salbp/gunther")


def problem_from(spec: str) -> AssemblyProblem:
    """``product:N:SEED`` (``generate_product(N, SEED)``) or a problem name, with the library's
    derived HRC data (:func:`~hrc_asp.problem.derive_hrc`, keyed as ``generate --hrc`` and
    ``NAME+hrc`` key it)."""
    if spec.startswith("product:"):
        _, n, seed = spec.split(":")
        product = generate_product(int(n), int(seed))
        return derive_hrc(product, product.name + HRC_SUFFIX)
    return load_problem(spec + HRC_SUFFIX)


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
