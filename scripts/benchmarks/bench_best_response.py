"""How far the best response and the team optimum get on product-like problems in a time limit.

For each size ``n`` a generated product (``generate_product(n, seed)``), and each named
problem (``salbp/mitchell``), takes the library's derived HRC data
(:func:`~hrc_asp.problem.derive_hrc`: which tasks the robot can do, its times, the ergonomic
loads, the fatigued human).
Beside the fatigued human, ``solve_best_response`` (the robot's best response) and
``solve_team`` (the team optimum) each search for at most each time limit; the table gives the
makespan found, the proven lower bound, the open gap ``(makespan - bound) / makespan``, whether
it is proven, the nodes and the wall time. Nothing is asserted, the script only reports.

``--human`` and ``--samples`` put another human beside the robot (a stochastic one needs
samples: the best response is then over that many sampled episodes).

Usage::

    HRC_ASP_DATA=DIR python scripts/benchmarks/bench_best_response.py
        [--sizes 12,16,20,30,40,salbp/mitchell,salbp/gunther]
        [--time-limits 60,150] [--seed 0] [--solvers best-response,team]
        [--human fatigued] [--samples K]
"""

from __future__ import annotations

import argparse
import platform

import numpy as np

from hrc_asp.problem.hrc_data import HRC_SUFFIX, derive_hrc
from hrc_asp.problem.io import load_problem
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.product import generate_product
from hrc_asp.solver.best_response import solve_best_response
from hrc_asp.solver.team import solve_team


def problem_of(spec: str, seed: int) -> AssemblyProblem:
    """A size ``n`` (the generated product ``generate_product(n, seed)``) or a problem name
    (e.g. ``salbp/mitchell``), with the library's derived HRC data."""
    if spec.isdigit():
        product = generate_product(int(spec), seed)
        return derive_hrc(product, product.name + HRC_SUFFIX)
    return load_problem(f"{spec}+hrc")


def measure(solver: str, problem: AssemblyProblem, limit: float, human: str,
            samples: int | None) -> dict[str, object]:
    """One search: what it found and proved."""
    if solver == "best-response":
        found = solve_best_response(problem, human, time_limit=limit, samples=samples)
        makespan, bound, unwanted = found.makespan, found.lower_bound, found.unwanted
        if found.unwanted_lower_bound < found.unwanted:
            bound = None  # not even the unwanted count is proven: no makespan gap to give
    else:
        solution = solve_team(problem, human, time_limit=limit)
        found = solution
        makespan, bound, unwanted = solution.makespan, solution.lower_bound, 0
    gap = None if makespan is None or bound is None or not np.isfinite(bound) else \
        (makespan - bound) / makespan
    return {"makespan": makespan, "bound": bound, "gap": gap, "optimal": found.optimal,
            "unwanted": unwanted, "nodes": found.nodes, "wall": found.wall_time_s}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="12,16,20,30,40,salbp/mitchell,salbp/gunther")
    parser.add_argument("--time-limits", default="60,150")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--solvers", default="best-response,team")
    parser.add_argument("--human", default="fatigued")
    parser.add_argument("--samples", type=int, default=None)
    args = parser.parse_args()
    sizes = args.sizes.split(",")
    limits = [float(s) for s in args.time_limits.split(",")]
    solvers = args.solvers.split(",")
    print(f"# {platform.processor() or platform.machine()}, Python "
          f"{platform.python_version()}; products seed {args.seed}, {args.human} human"
          + ("" if args.samples is None else f", {args.samples} sampled episodes"))
    print("| tasks | solver | limit [s] | makespan | bound | gap | proven | unwanted | nodes "
          "| wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for n in sizes:
        problem = problem_of(n, args.seed)
        for solver in solvers:
            for limit in limits:
                r = measure(solver, problem, limit, args.human, args.samples)
                shown = {key: "n/a" if r[key] is None else f"{r[key]:.2f}"
                         for key in ("makespan", "bound")}
                gap = "n/a" if r["gap"] is None else f"{100 * r['gap']:.1f} %"
                print(f"| {n} | {solver} | {limit:g} | {shown['makespan']} | {shown['bound']} "
                      f"| {gap} | {'yes' if r['optimal'] else 'no'} | {r['unwanted']} "
                      f"| {r['nodes']} | {r['wall']:.1f} |", flush=True)
                if r["optimal"]:
                    break  # a longer limit finds the same


if __name__ == "__main__":
    main()
