"""Planning time per episode of the model-based learner, beside one environment episode.

What is measured, in one process and one run, for each problem (the airplane and generated
problems of ``--tasks`` tasks with 3 preference rules): the learner trains for ``--episodes``
episodes, and the time of every episode's planning (drawing a model from the posterior and
planning on it, :meth:`_Learner.next_plan`) is recorded; the median over the episodes after
the first (which has nothing to plan) is reported. The environment's episode is timed on the
same environment with a masked random agent (reset included, median of ``--env-episodes``).
``ratio`` is planning time / environment episode time. The goals are at most 10 ms per episode
on the airplane and at most 200 ms on a 20-task problem; nothing is asserted, the script only
reports (and says whether the plans were exact or by beam search).

With ``--products``, the planner itself is measured at product size on the true step costs of
real products (the suite's ``salbp/<name>`` entries, built here from the problem: base times,
corrections, the setup transitions, the preferences as forbidden rules; the learner never reads a
problem) and of product-like problems of ``--product-sizes`` tasks. ``gap`` is the plan's time
against the reference: the suite's reference table for its entries
(docs/benchmarks/results/salbp/<name>.json ``result.time``: the DP's optimum up to 60 tasks,
the bounded search's time beyond), ``hrc_asp.solver.solve_reference`` measured in the same
run for the product-like problems (``ref s``: its seconds), cold (a fresh planner: its DP
attempt, then the search from the greedy start) and warm (the planner first planned a model drawn
around the true one, ``--noise`` relative, then the true one from that plan), with each plan's
seconds; then the learner's median and largest planning seconds per episode over
``--episodes`` episodes on the same problem (``learn s/ep``: drawing the model from the
posterior included; ``plan s``: the planner's own).

BLAS runs on one thread (set here unless the environment says otherwise): the matrices are
small (a 20-task time model has 192 weights), and threads only contend, above all on a machine
shared with other work, where multithreaded BLAS made the same planning ten times slower.

Usage::

    python scripts/benchmarks/bench_planning.py [--episodes N] [--tasks 20] [--seeds 0 1 2]
    python scripts/benchmarks/bench_planning.py --products [salbp/kilbrid ...] \
        [--product-sizes 48 100 150] [--episodes 30]
"""

from __future__ import annotations

import argparse
import os

for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")  # before NumPy loads its BLAS

import json  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from hrc_asp import generate  # noqa: E402
from hrc_asp.envs.assembly_sequence import AssemblySequenceEnv  # noqa: E402
from hrc_asp.policies.model_based import ModelBased  # noqa: E402
from hrc_asp.policies.model_based import learner as learner_module  # noqa: E402
from hrc_asp.policies.model_based.costs import StepCosts  # noqa: E402
from hrc_asp.policies.model_based.planner import Model, known_model  # noqa: E402
from hrc_asp.policies.model_based.search_planner import Planner  # noqa: E402
from hrc_asp.problem.product import generate_product  # noqa: E402
from hrc_asp.problem.suite import load_entry  # noqa: E402
from hrc_asp.solver import solve_reference  # noqa: E402


def planning_times(problem: Any, seed: int, episodes: int,
                   planner_times: list[float] | None = None) -> tuple[list[float], bool]:
    """Seconds spent planning in each episode after the first (drawing the model included),
    and whether a warning said that beam search replaced the exact DP; ``planner_times``, if
    given, gets the planner's own seconds of each of those episodes."""
    times: list[float] = []
    original = learner_module._Belief.next_plan
    original_plan = Planner.plan
    spent = [0.0]

    def timed(self: Any) -> list[int] | None:
        spent[0] = 0.0
        start = time.perf_counter()
        result = original(self)
        if self.time is not None:
            times.append(time.perf_counter() - start)
            if planner_times is not None:
                planner_times.append(spent[0])
        return result

    def timed_plan(self: Any, *args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return original_plan(self, *args, **kwargs)
        finally:
            spent[0] += time.perf_counter() - start

    learner_module._Belief.next_plan = timed  # type: ignore[method-assign]
    Planner.plan = timed_plan  # type: ignore[method-assign]
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ModelBased(problem, seed).learn(episodes)
    finally:
        learner_module._Belief.next_plan = original  # type: ignore[method-assign]
        Planner.plan = original_plan  # type: ignore[method-assign]
    return times, any("beam search" in str(w.message) for w in caught)


def episode_time(problem: Any, episodes: int) -> float:
    """Median seconds of one environment episode with a masked random agent."""
    env = AssemblySequenceEnv(problem, invalid_action="raise")
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    times = []
    for _ in range(episodes):
        start = time.perf_counter()
        _, info = env.reset()
        while True:
            valid = np.flatnonzero(info["action_mask"])
            _, _, terminated, truncated, info = env.step(int(valid[rng.integers(valid.size)]))
            if terminated or truncated:
                break
        times.append(time.perf_counter() - start)
    return statistics.median(times)


#: The suite's reference table (one JSON file per entry).
RESULTS = Path(__file__).resolve().parents[2] / "docs" / "benchmarks" / "results"
#: The suite's real products the planner is measured on by default (25 to 111 tasks).
PRODUCTS = ("salbp/gunther", "salbp/kilbrid", "salbp/hahn", "salbp/warnecke", "salbp/tonge70",
            "salbp/arc83", "salbp/arc111")


true_model = known_model  # the problem's own model, the known answer


def timed_plan(planner: Planner, model: Model) -> tuple[list[int], float]:
    start = time.perf_counter()
    found = planner.plan(model)
    assert found is not None
    return found.sequence, time.perf_counter() - start


def product_rows(names: list[str], sizes: list[int], episodes: int, noise: float) -> None:
    """The planner's gap and seconds per plan, cold and warm, on true costs of products."""
    hp = ModelBased.defaults
    options = {key: hp[key] for key in ("max_states", "beam_width", "search_work",
                                        "warm_work")}
    problems = [(name, load_entry(name)) for name in names]
    problems += [(f"product({n}, 0)", generate_product(n, 0, n_preferences=3)) for n in sizes]
    print(f"{'problem':<16} {'tasks':>5} {'reference':>10} {'ref s':>7} {'cold %':>7} "
          f"{'cold s':>7} {'warm %':>7} {'warm s':>7} {'learn s/ep':>10} {'max s':>6} "
          f"{'plan s':>7} {'max s':>7}")
    for name, problem in problems:
        start = time.perf_counter()
        table = RESULTS / f"{name}.json"
        reference = json.loads(table.read_text())["result"]["time"] if table.is_file() \
            else solve_reference(problem).time
        reference_s = time.perf_counter() - start
        model = true_model(problem)
        cold, cold_s = timed_plan(Planner(**options, skip_tolerance=0.0), model)
        rng = np.random.default_rng(0)
        costs = model.costs
        drawn = Model(StepCosts(*(x * rng.uniform(1 - noise, 1 + noise, x.shape) for x in
                                  (costs.base, costs.corrections, costs.transition))),
                      model.prereq, model.penalty, model.forbidden)
        planner = Planner(**options, skip_tolerance=0.0)
        planner.plan(drawn)
        warm, warm_s = timed_plan(planner, model)
        for sequence in (cold, warm):
            assert problem.is_feasible(sequence)
            assert not problem.is_unwanted(problem.ids_of(sequence))
        planner_s: list[float] = []
        times, _ = planning_times(problem, 0, episodes, planner_s)
        gaps = [100 * (problem.sequence_time(s) / reference - 1) for s in (cold, warm)]
        print(f"{name:<16} {problem.n_tasks:5d} {reference:10.1f} {reference_s:7.1f} "
              f"{gaps[0]:7.3f} {cold_s:7.3f} {gaps[1]:7.3f} {warm_s:7.3f} "
              f"{statistics.median(times):10.3f} {max(times):6.3f} "
              f"{statistics.median(planner_s):7.3f} {max(planner_s):7.3f}", flush=True)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--episodes", type=int, default=60, help="training episodes per problem")
    parser.add_argument("--env-episodes", type=int, default=200,
                        help="random-agent episodes timed for the ratio")
    parser.add_argument("--tasks", type=int, default=20, help="size of the generated problems")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2],
                        help="generator seeds of the generated problems")
    parser.add_argument("--products", nargs="*", default=None, metavar="NAME",
                        help="measure the planner on these suite entries' true costs instead "
                             f"(none named: {' '.join(PRODUCTS)})")
    parser.add_argument("--product-sizes", type=int, nargs="*", default=[48, 100, 150],
                        help="sizes of the product-like problems measured with --products")
    parser.add_argument("--noise", type=float, default=0.05,
                        help="relative spread of the model a warm plan starts after")
    args = parser.parse_args(argv)
    if args.products is not None:
        product_rows(list(args.products or PRODUCTS), args.product_sizes, args.episodes,
                     args.noise)
        return
    problems: list[tuple[str, Any, float]] = [("airplane", "airplane", 0.010)]
    problems += [(f"generate({args.tasks}, {s})", generate(args.tasks, s, n_preferences=3),
                  0.200) for s in args.seeds]
    print(f"{'problem':<18} {'plan ms/ep':>10} {'max ms':>8} {'env ms/ep':>10} {'ratio':>8} "
          f"{'search':>7} goal")
    for name, problem, goal in problems:
        times, beam = planning_times(problem, 0, args.episodes)
        plan_s = statistics.median(times)
        env_s = episode_time(problem, args.env_episodes)
        verdict = "met" if plan_s <= goal else "MISSED"
        print(f"{name:<18} {plan_s * 1e3:10.2f} {max(times) * 1e3:8.2f} {env_s * 1e3:10.3f} "
              f"{plan_s / env_s:8.1f} {'beam' if beam else 'exact':>7} <= {goal * 1e3:.0f} ms "
              f"{verdict}")


if __name__ == "__main__":
    main()
