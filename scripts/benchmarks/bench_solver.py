"""Wall time of the exact solver, ``hrc_asp.solve``, on the airplane and on random problems.

What is measured: the wall time of one ``hrc_asp.solve(problem)`` call (the DP over all
sequences, the DP over wanted sequences when the problem has preferences, and the backtracking
of the optimal sequences), for the built-in airplane and for ``hrc_asp.generate(n, seed)``
problems of ``--sizes`` tasks (default 12, 16 and 20) and ``--seeds`` (default 0, 1, 2).
Generating a problem is not timed. Each solve is repeated ``--repeats`` times and the median
is reported (a solve that takes more than 5 s runs once). For every problem the script also
prints the number of feasible (and wanted) sequences and how many states the DP kept, summed
over its layers, for the all-sequences DP and the wanted-sequences DP; the state counts are
read by wrapping the solver's private ``_DynamicProgram.run`` (a sum of array sizes per call,
negligible next to the solve) and show "n/a" if the solver's internals change.

Reference: in the same run, the median time of sorting 10^6 random float64 numbers with
``numpy.sort`` (a fixed NumPy workload; the solver's time is mostly NumPy sorting, gathering
and reductions over large arrays). How to read the ratio: ``ratio = solve time / reference
time``, i.e. the solve time in units of that sort, which takes out most of the machine's speed;
a ratio of 10 means the solve took as long as ten such sorts. The goal printed at the end is
a 20-task random problem in under 30 s (its slowest seed); nothing is asserted.

``--profile`` runs the slowest problem once more under cProfile and prints where its time goes.

Usage::

    python scripts/benchmarks/bench_solver.py [--sizes 12 16 20] [--seeds 0 1 2] [--repeats 5]
        [--edge-probability P] [--profile]
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import platform
import pstats
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

import hrc_asp
from hrc_asp.solver import dp as solver_module

GOAL_TASKS = 20
GOAL_SECONDS = 30.0
SINGLE_RUN_SECONDS = 5.0  # a solve slower than this is not repeated


def reference_workload() -> Callable[[], None]:
    """A fixed NumPy workload: sort 10^6 random float64 numbers (data drawn once, untimed)."""
    data = np.random.default_rng(0).random(1_000_000)

    def work() -> None:
        np.sort(data)

    return work


def median_time(work: Callable[[], object], repeats: int) -> tuple[float, list[float]]:
    """Median wall time of ``work()`` over ``repeats`` calls (one call if the first is slow)."""
    times: list[float] = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
        if times[0] > SINGLE_RUN_SECONDS:
            break
    return statistics.median(times), times


@contextlib.contextmanager
def counting_states() -> Iterator[list[int | None]]:
    """Record, per DP run inside the block, the number of states summed over its layers."""
    counts: list[int | None] = []
    dp_class = getattr(solver_module, "_DynamicProgram", None)
    original = getattr(dp_class, "run", None)
    if dp_class is None or original is None:
        yield counts
        return

    def run(self, *args, **kwargs):
        layers = original(self, *args, **kwargs)
        try:
            counts.append(sum(int(layer.best.size) for layer in layers))
        except (AttributeError, TypeError):
            counts.append(None)
        return layers

    dp_class.run = run
    try:
        yield counts
    finally:
        dp_class.run = original


@dataclass
class Result:
    label: str
    size: int | None
    seed: int | None
    preferences: str
    sequences: int
    wanted: int
    states: list[int | None] = field(default_factory=list)
    seconds: float = 0.0
    problem: hrc_asp.AssemblyProblem | None = None


def measure(label: str, problem: hrc_asp.AssemblyProblem, size: int | None, seed: int | None,
            repeats: int) -> Result:
    solution = None
    states: list[int | None] = []

    def work() -> None:
        nonlocal solution, states
        with counting_states() as counts:
            solution = hrc_asp.solve(problem)
        states = list(counts)

    seconds, _ = median_time(work, repeats)
    assert solution is not None
    kinds = ",".join(rule.kind for rule in problem.preferences) or "-"
    return Result(label, size, seed, kinds, solution.sequences, solution.wanted_sequences,
                  states, seconds, problem)


def fmt_count(value: int | None) -> str:
    if value is None:
        return "n/a"
    return f"{value:,}" if value < 10**9 else f"{value:.3e}"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[12, 16, 20],
                        help="task counts of the random problems (default: %(default)s)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2],
                        help="generator seeds per size (default: %(default)s)")
    parser.add_argument("--repeats", type=int, default=5,
                        help="solves per problem, median reported (default: %(default)s)")
    parser.add_argument("--edge-probability", type=float, default=None,
                        help="hrc_asp.generate's edge_probability (default: the generator's); "
                             "lower means fewer precedence constraints and more DP states")
    parser.add_argument("--profile", action="store_true",
                        help="profile the slowest problem with cProfile and print the top")
    args = parser.parse_args(argv)
    if args.repeats < 1 or min(args.sizes) < 1:
        parser.error("--repeats and --sizes must be >= 1")

    print(f"python {platform.python_version()} ({platform.python_implementation()}), "
          f"numpy {np.__version__}, hrc_asp {hrc_asp.__version__}")
    print(f"platform {platform.platform()}, {platform.machine()}")
    gen_kwargs = ({} if args.edge_probability is None
                  else {"edge_probability": args.edge_probability})
    print(f"hrc_asp.generate(n, seed{', ' + repr(gen_kwargs) if gen_kwargs else ''}); "
          f"{args.repeats} solve(s) per problem, median reported")
    sys.stdout.flush()

    wall = time.perf_counter()
    reference = reference_workload()
    reference()  # warm-up
    ref_before, _ = median_time(reference, 5)

    results = [measure("airplane", hrc_asp.load_problem("airplane"), None, None, args.repeats)]
    for size in args.sizes:
        for seed in args.seeds:
            problem = hrc_asp.generate(size, seed, **gen_kwargs)
            results.append(measure(problem.name, problem, size, seed, args.repeats))
    ref_after, _ = median_time(reference, 5)
    ref_seconds = statistics.median([ref_before, ref_after])
    wall = time.perf_counter() - wall

    print(f"\nreference: numpy.sort of 10^6 float64, {ref_seconds * 1e3:.1f} ms "
          f"(median before the solves {ref_before * 1e3:.1f} ms, after {ref_after * 1e3:.1f} ms)")
    header = (f"{'problem':<16} {'tasks':>5} {'preferences':<18} {'sequences':>14} "
              f"{'wanted':>14} {'DP states all/wanted':>22} {'time':>10} {'ratio':>9}")
    print()
    print(header)
    print("-" * len(header))
    for r in results:
        assert r.problem is not None
        states = "/".join(fmt_count(s) for s in r.states) or "n/a"
        print(f"{r.label:<16} {r.problem.n_tasks:>5} {r.preferences:<18} "
              f"{fmt_count(r.sequences):>14} {fmt_count(r.wanted):>14} {states:>22} "
              f"{r.seconds * 1e3:>8.1f}ms {r.seconds / ref_seconds:>9.2f}")

    print("\nslowest seed per size:")
    for size in args.sizes:
        worst = max((r for r in results if r.size == size), key=lambda r: r.seconds)
        line = (f"  {size:>3} tasks: max {worst.seconds * 1e3:.1f} ms (seed {worst.seed}), "
                f"ratio {worst.seconds / ref_seconds:.2f}")
        if size == GOAL_TASKS:
            met = "met" if worst.seconds < GOAL_SECONDS else "MISSED"
            line += f"  goal < {GOAL_SECONDS:.0f} s: {met}"
        print(line)
    if GOAL_TASKS not in args.sizes:
        print(f"  (goal: a {GOAL_TASKS}-task problem in < {GOAL_SECONDS:.0f} s; "
              f"pass --sizes {GOAL_TASKS} to check it)")
    print(f"\ntotal wall time {wall:.1f} s")

    if args.profile:
        slowest = max(results, key=lambda r: r.seconds)
        print(f"\ncProfile of solve({slowest.label}), top 15 by own time:")
        profiler = cProfile.Profile()
        profiler.runcall(hrc_asp.solve, slowest.problem)
        pstats.Stats(profiler, stream=sys.stdout).sort_stats("tottime").print_stats(15)


if __name__ == "__main__":
    main()
