"""Robot learners beside one partner each: the makespan over assemblies 11-20 against the
robot's best response.

For each human (the roster, the held-out presets and draws of the randomized family) and
each robot learner, one run on ``RobotAssist-v0`` (airplane by default, deterministic times,
default rules) for enough steps to finish 20 assemblies, trained from scratch beside that
human (the model-based robot from its prior). Per run: the mean makespan of assemblies
11-20, its gap to the reference, the unwanted assemblies and fatigue violations (peak above
the human's limit) among them. PPO is also trained for ``--ppo-steps`` steps (default 3 000
and 50 000, the latter beside ``fatigued`` only unless ``--ppo-all``); its final policy then
plays 10 assemblies.

The reference (:func:`reference`) is the robot's best response beside that human
(``solve_best_response``, proven on the airplane); beside a human who draws its choices
(Boltzmann, adaptive) it is the best robot that acts on what it has seen over 20 sampled
assemblies, which are not the learners' own, so a learner can land a little below it. For
those, ``--oracle`` also plays the model-based robot's planner told the true partner
(:func:`oracle`), and ``--seeds K`` averages every number over K trial seeds.

Usage::

    python scripts/benchmarks/bench_robot_learning.py [--humans NAME,...] [--learners A,B]
        [--problem airplane] [--ppo-steps 3000,50000] [--seeds K] [--oracle] [--out DIR]
    HRC_ASP_DATA=DIR python scripts/benchmarks/bench_robot_learning.py --product-tasks 20,40
        [--products salbp/mitchell,salbp/gunther] [--assemblies 30]

``--product-tasks`` plays the model-based and the greedy robot beside the fatigued human on
products with the library's derived HRC data (:func:`hrc_product`: generated ones of the
given sizes, and ``--products`` named ones): the mean makespan of the last 10 of
``--assemblies`` assemblies against the best response found in 150 s, and the seconds per
assembly.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.humans import make_human
from hrc_asp.policies.registry import get_learner
from hrc_asp.problem import load_problem
from hrc_asp.problem.hrc_data import HRC_SUFFIX, derive_hrc
from hrc_asp.problem.product import generate_product
from hrc_asp.solver.best_response import solve_best_response

#: Assemblies 11-20 (1-based): the ones measured.
WINDOW = slice(10, 20)
ROSTER = ("fatigued", "fatigued-fast", "fatigued-slow", "fatigued-slow-recovery",
          "boltzmann-fatigued", "adaptive")
#: The partners that draw their choices (the others, beside deterministic times, repeat
#: the same assembly for the same robot).
STOCHASTIC = ("boltzmann", "boltzmann-fatigued", "adaptive")
#: Sampled assemblies of the best response beside a partner who draws its choices.
SAMPLES = 20
RANDOMIZED = {"inner": "fatigued", "fatigue_rate": "uniform(0.01, 0.04)",
              "recovery_rate": "uniform(0.025, 0.10)"}


def humans(draws: int) -> dict[str, tuple[str, dict[str, Any]]]:
    """Every partner: name -> (model, options); the randomized draws as fixed fatigued humans
    (one draw of the family each, seeded by its number)."""
    out: dict[str, tuple[str, dict[str, Any]]] = {h: (h, {}) for h in ROSTER}
    out["fatigued-fast-recovery"] = ("fatigued-fast-recovery", {})
    out["boltzmann-fatigued-beta0.3"] = ("boltzmann-fatigued", {"beta": 0.3})
    problem = load_problem("airplane")
    for k in range(draws):
        population = make_human("randomized", problem, **RANDOMIZED)
        population.reset(np.random.default_rng(1000 + k))
        out[f"randomized-{k}"] = ("fatigued", dict(population.drawn))
    return out


def reference(problem: Any, model: str, options: dict[str, Any], seed: int,
              samples: int = SAMPLES, time_limit: float = 150.0) -> dict[str, float]:
    """The robot's best response beside the partner (``solve_best_response``): its makespan
    and share of unwanted assemblies; beside a partner who draws its choices, over
    ``samples`` sampled assemblies (the best robot that acts on what it has seen)."""
    result = solve_best_response(load_problem(problem), model, options, seed=seed,
                                 samples=samples if model in STOCHASTIC else None,
                                 time_limit=time_limit)
    count = result.samples or 1
    return {"makespan": float(result.makespan), "unwanted": result.unwanted / count,
            "optimal": bool(result.optimal), "lower_bound": float(result.lower_bound),
            "source": "proven" if result.optimal else "best found"}


def oracle(problem: str, model: str, options: dict[str, Any], seed: int,
           partners: int = 6) -> dict[str, float]:
    """The model-based robot's planner told the true partner (``partners`` copies of its
    model, each drawing on its own) over assemblies 11-20: the best robot found beside a
    stochastic human, which no learner of it should beat by much."""
    from hrc_asp.policies.team.model_based_planner import Planner
    from hrc_asp.policies.team.model_based_sim import TeamSimulator, TeamView
    from hrc_asp.seeding import trial_seeds

    env = RobotAssistEnv(problem, human_model=model, human_options=options)
    env.reset(seed=trial_seeds(seed).env)
    human = make_human(model, env.problem, **options)
    rate = float(getattr(human, "options", {}).get("fatigue_rate", 0.0))
    sim = TeamSimulator(env.problem, env.team.rules, human)
    planner = Planner(sim)
    rng = np.random.default_rng(seed)
    rows = []
    while len(rows) < WINDOW.stop:
        view = TeamView.of(env.team)
        teams = [sim.team_at(view, make_human(model, env.problem, **options), rate,
                             np.random.default_rng(int(rng.integers(2**63))))
                 for _ in range(partners)]
        _, _, terminated, truncated, info = env.step(planner.choose(teams))
        if terminated or truncated:
            rows.append(info)
            env.reset()
    window = rows[WINDOW]
    return {"makespan": float(np.mean([r["makespan"] for r in window])),
            "unwanted": float(sum(r["unwanted"] for r in window))}


def run_learner(name: str, problem: str, model: str, options: dict[str, Any], seed: int,
                steps: int, limit: float | None) -> dict[str, Any]:
    """One run; assemblies 11-20 of its episode log."""
    learner = get_learner(name)(problem, seed=seed,
                                env_kwargs={"human_model": model, "human_options": options})
    start = time.perf_counter()
    result = learner.learn(steps=steps)
    wall = time.perf_counter() - start
    window = result.records[WINDOW]
    if len(window) < WINDOW.stop - WINDOW.start:
        raise RuntimeError(f"{name} beside {model}: {len(result.records)} assemblies in "
                           f"{steps} steps")
    return {"makespan": float(np.mean([r.makespan for r in window])),
            "unwanted": int(sum(r.unwanted for r in window)),
            "violations": int(sum(limit is not None and r.peak_fatigue > limit
                                  for r in window)),
            "seconds_per_assembly": wall / len(result.records), "policy": result.policy}


def evaluate_policy(policy: Any, problem: str, model: str, options: dict[str, Any], seed: int,
                    limit: float | None, episodes: int = 10) -> dict[str, Any]:
    """A trained policy's ``episodes`` assemblies (after the training's)."""
    env = RobotAssistEnv(problem, human_model=model, human_options=options)
    observation, info = env.reset(seed=seed + 1)
    rows = []
    while len(rows) < episodes:
        observation, _, terminated, truncated, info = env.step(
            policy.act(observation, info["action_mask"]))
        if terminated or truncated:
            rows.append(info)
            observation, info = env.reset()
    return {"makespan": float(np.mean([r["makespan"] for r in rows])),
            "unwanted": int(sum(r["unwanted"] for r in rows)),
            "violations": int(sum(limit is not None and r["peak_fatigue"] > limit
                                  for r in rows))}


def hrc_product(spec: str, seed: int = 0) -> Any:
    """A generated product of ``spec`` tasks (``generate_product(n, seed)``) or a named one,
    with the library's derived HRC data (as ``generate --hrc`` and ``NAME+hrc`` give it)."""
    if spec.isdigit():
        product = generate_product(int(spec), seed)
        return derive_hrc(product, product.name + HRC_SUFFIX)
    return load_problem(spec + HRC_SUFFIX)


def product_rows(specs: list[str], assemblies: int, seed: int) -> list[dict[str, Any]]:
    """The model-based and the greedy robot beside the fatigued human on products: the mean
    makespan of the last 10 assemblies against the best response, unwanted ones, seconds per
    assembly."""
    rows = []
    for spec in specs:
        problem = hrc_product(spec, seed)
        ref = reference(problem, "fatigued", {}, seed)
        print(f"product {spec}: best response {ref['makespan']:.2f} ({ref['source']}, bound "
              f"{ref['lower_bound']:.2f}, unwanted {ref['unwanted']:g})", flush=True)
        greedy = get_learner("robot-greedy")(problem, seed=seed,
                                             env_kwargs={"human_model": "fatigued"})
        per_assembly = np.mean([r.steps for r in greedy.learn(steps=20 * problem.n_tasks
                                                              ).records])
        for name in ("robot-model-based", "robot-greedy"):
            learner = get_learner(name)(problem, seed=seed, env_kwargs={"human_model": "fatigued"})
            start = time.perf_counter()
            records = []
            steps = int(1.2 * per_assembly * assemblies) + 1
            while len(records) < assemblies:  # enough steps for the assemblies
                records = learner.learn(steps=steps).records
                steps *= 2
            wall = time.perf_counter() - start
            last = records[assemblies - 10:assemblies]
            makespan = float(np.mean([r.makespan for r in last]))
            row = {"product": spec, "tasks": problem.n_tasks, "learner": name,
                   "assemblies": f"{assemblies - 9}-{assemblies}", "makespan": makespan,
                   "reference": ref["makespan"], "reference_source": ref["source"],
                   "gap_percent": 100 * (makespan / ref["makespan"] - 1),
                   "unwanted": int(sum(r.unwanted for r in last)),
                   "reference_unwanted_share": ref["unwanted"],
                   "seconds_per_assembly": wall / len(records)}
            rows.append(row)
            print(f"product {spec} {name:18s} assemblies {row['assemblies']}: makespan "
                  f"{makespan:7.2f} gap {row['gap_percent']:6.2f}% unwanted "
                  f"{row['unwanted']}/10, {row['seconds_per_assembly']:.2f} s per assembly",
                  flush=True)
    return rows


def _mean(results: list[dict[str, Any]]) -> dict[str, Any]:
    """The mean of each number over the seeds' results (the other values: the first's)."""
    out = dict(results[0])
    for key, value in out.items():
        if isinstance(value, int | float) and not isinstance(value, bool):
            out[key] = float(np.mean([r[key] for r in results]))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problem", default="airplane")
    parser.add_argument("--humans", default="")
    parser.add_argument("--draws", type=int, default=10)
    parser.add_argument("--learners", default="robot-model-based,robot-greedy,robot-ppo")
    parser.add_argument("--steps", type=int, default=120, help="enough for 20 assemblies")
    parser.add_argument("--ppo-steps", default="3000,50000")
    parser.add_argument("--ppo-all", action="store_true")
    parser.add_argument("--oracle", action="store_true",
                        help="also the planner told the true partner (for stochastic humans)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seeds", type=int, default=1,
                        help="trial seeds seed..seed+K-1; the table holds their mean")
    parser.add_argument("--out", default="/tmp/bench_robot_learning")
    parser.add_argument("--product-tasks", default="",
                        help="instead: generated products of these sizes (e.g. 20,40)")
    parser.add_argument("--products", default="",
                        help="with --product-tasks: named products too (e.g. salbp/mitchell)")
    parser.add_argument("--assemblies", type=int, default=30)
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.product_tasks or args.products:
        specs = [s for s in (*args.product_tasks.split(","), *args.products.split(",")) if s]
        rows = product_rows(specs, args.assemblies, args.seed)
        (out / "products.json").write_text(json.dumps(rows, indent=1))
        return
    partners = humans(args.draws)
    chosen = [h for h in args.humans.split(",") if h] or list(partners)
    problem = load_problem(args.problem)
    rows = []
    for label in chosen:
        model, options = partners[label]
        limit = make_human(model, problem, **options).fatigue_limit
        seeds = range(args.seed, args.seed + args.seeds)
        ref = _mean([reference(args.problem, model, options, s) for s in seeds])
        best = _mean([oracle(args.problem, model, options, s) for s in seeds]) \
            if args.oracle else None
        print(f"{label:28s} best response {ref['makespan']:7.2f} ({ref['source']}, unwanted "
              f"share {ref['unwanted']:g})" + ("" if best is None else
                                        f"; planner told the partner {best['makespan']:7.2f}"),
              flush=True)
        runs: list[tuple[str, dict[str, Any]]] = []
        for name in [n for n in args.learners.split(",") if n]:
            runs.append((f"{name} @20", _mean([
                run_learner(name, args.problem, model, options, s, args.steps, limit)
                for s in seeds])))
            if name == "robot-ppo":
                for steps in (int(s) for s in args.ppo_steps.split(",") if s):
                    if steps > 3000 and label != "fatigued" and not args.ppo_all:
                        continue
                    evaluated = []
                    for s in seeds:
                        trained = run_learner(name, args.problem, model, options, s, steps,
                                              limit)
                        evaluated.append({
                            **evaluate_policy(trained["policy"], args.problem, model, options,
                                              s, limit),
                            "seconds_per_assembly": trained["seconds_per_assembly"]})
                    runs.append((f"{name} @{steps}", _mean(evaluated)))
        for learner, run in runs:
            row = {"human": label, "learner": learner, "reference": ref["makespan"],
                   "oracle": None if best is None else best["makespan"],
                   "reference_unwanted_share": ref["unwanted"], "reference_source": ref["source"],
                   "makespan": run["makespan"],
                   "gap_percent": 100 * (run["makespan"] / ref["makespan"] - 1),
                   "gap_to_oracle_percent": None if best is None else
                   100 * (run["makespan"] / best["makespan"] - 1),
                   "seeds": args.seeds,
                   "unwanted": run["unwanted"], "violations": run["violations"],
                   "seconds_per_assembly": run["seconds_per_assembly"]}
            rows.append(row)
            print(f"{label:28s} {learner:22s} {row['makespan']:7.2f} ref {ref['makespan']:7.2f}"
                  f" oracle {row['oracle'] or float('nan'):7.2f}"
                  f" gap {row['gap_percent']:6.2f}% unwanted {row['unwanted']:g} viol "
                  f"{row['violations']:g} {row['seconds_per_assembly']:.2f} s/asm", flush=True)
        (out / "results.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
