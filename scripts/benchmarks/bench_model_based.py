"""The model-based learner's budget table on real products: gap, unwanted and time per episode.

For each problem of a group, each learner (default: ``model-based`` and
``model-based-episode``, the two time signals) and each seed, one trial of the paper's study
(:class:`hrc_asp.experiments.paper.trial.Trial`, run by the study runner: atomic logs,
resumable per trial, parallel over ``--jobs`` processes). The numbers come **from the logged
sequences**: each episode's deterministic time is recomputed by
``problem.sequence_time(sequence)`` and its verdict by ``problem.is_unwanted(sequence)``; the
learner's own view is never read. Per trial:

* gap [%] of the mean time of the wanted episodes of the windows 41-50, 81-100, 91-100,
  151-200, the last 50 and the last 20 (1-based, inclusive; a window past the run is left out)
  against the reference: the optimum where it is proven, else the proven lower bound (a gap to
  a bound is an upper bound on the true gap);
* cumulative unwanted assemblies after 50, 100 and 200 episodes;
* seconds per episode: the trial's training wall time over its episodes.

Per problem and learner: the mean over seeds and the worst seed, and pass/fail against the
group's targets (on the mean over seeds; on the worst seed where the target says every seed).
The references: the suite's reference table (``docs/benchmarks/results/<entry>.json``) where
its ``problem_sha256`` is the problem's, else the scaling study's record, else solved here
(:func:`hrc_asp.solver.solve_reference`) and kept in the run folder.

Groups: ``25-60`` (default; the suite's SALBP products of 25 to 60 tasks), ``70-111``,
``product-48`` (``hrc-asp generate --structure product --tasks 48 --seed 0``, the scaling
study's), ``airplane-stochastic`` (20 seeds x 300 episodes, stochastic times). Results go to
``OUT/results.json`` (atomically, after each problem) and the table to ``OUT/table.md`` and
standard output.

Usage::

    python scripts/benchmarks/bench_model_based.py [--group G | --problems NAME,...]
        [--seeds K] [--episodes E] [--learners A,B] [--jobs J] [--out DIR]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hrc_asp.errors import StudyError
from hrc_asp.experiments.paper.trial import Trial, run_trial
from hrc_asp.experiments.runner import read_record, read_rows, run_trials, trial_paths, write_json
from hrc_asp.output import write_atomically
from hrc_asp.policies.registry import get_learner, learner_names
from hrc_asp.problem.io import load_problem, problem_to_toml
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.product import generate_product
from hrc_asp.problem.suite import ENTRIES, load_entry
from hrc_asp.solver import solve_reference

ROOT = Path(__file__).resolve().parents[2]
#: The suite's precomputed references (``result.time``, ``result.lower_bound``).
REFERENCE_TABLE = ROOT / "docs" / "benchmarks" / "results"
#: The scaling study's recorded references of its product-like problems.
SCALING_RECORDS = ROOT / "docs" / "scaling"
LEARNERS = ("model-based", "model-based-episode")
#: Episode windows (first, last), 1-based and inclusive.
WINDOWS = ((41, 50), (81, 100), (91, 100), (151, 200))
#: Windows counted back from the last episode.
TAILS = (50, 20)
UNWANTED_AT = (50, 100, 200)
PRODUCT_48 = "product-48"
AIRPLANE = "airplane"


@dataclass(frozen=True)
class Target:
    """One done-when limit: ``metric`` at most ``limit``, on the seeds' mean or worst."""

    metric: str
    limit: float
    over: str = "mean"  # "mean" or "worst"


@dataclass(frozen=True)
class Group:
    """A named list of problems with its setting, budget and targets."""

    problems: tuple[str, ...]
    setting: str = "deterministic"
    seeds: int = 5
    episodes: int = 200
    targets: tuple[Target, ...] = ()


def _salbp(low: int, high: int) -> tuple[str, ...]:
    return tuple(name for name, entry in ENTRIES.items()
                 if name.startswith("salbp/") and low <= entry.tasks <= high)


GROUPS: dict[str, Group] = {
    "25-60": Group(_salbp(25, 60), targets=(
        Target("gap_81_100", 1.0), Target("gap_last50", 0.5), Target("unwanted_200", 15),
        Target("s_per_episode", 1.0))),
    "70-111": Group(_salbp(70, 111), targets=(
        Target("gap_151_200", 2.0), Target("unwanted_200", 20), Target("s_per_episode", 2.0))),
    PRODUCT_48: Group((PRODUCT_48,), targets=(Target("gap_151_200", 1.0),)),
    "airplane-stochastic": Group((AIRPLANE,), setting="stochastic", seeds=20, episodes=300,
                                 targets=(Target("gap_last20", 1.0, "worst"),)),
}


# ----------------------------------------------------------------------- pure computation


def recomputed(problem: AssemblyProblem, rows: Sequence[dict[str, str]],
               ) -> tuple[np.ndarray, np.ndarray]:
    """Each logged episode's deterministic time (NaN: unfinished) and unwanted verdict, from
    its sequence (task ids, as the log holds them) and the problem alone."""
    times, unwanted = [], []
    for row in rows:
        ids = [int(task) for task in row["sequence"].split()]
        actions = [problem.index_of.get(task, -1) for task in ids]
        finished = row["finished"] == "True" and min(actions, default=-1) >= 0 and \
            problem.is_feasible(actions)
        times.append(problem.sequence_time(actions) if finished else math.nan)
        unwanted.append(finished and problem.is_unwanted(ids))
    return np.array(times, dtype=float), np.array(unwanted, dtype=bool)


def window_gap(times: np.ndarray, unwanted: np.ndarray, first: int, last: int,
               reference: float) -> float | None:
    """Gap [%] of the mean time of the wanted finished episodes ``first``..``last`` (1-based,
    inclusive) to ``reference``; None for a window past the run, NaN when none is wanted."""
    if first < 1 or last < first or last > len(times):
        return None
    window = slice(first - 1, last)
    wanted = times[window][~unwanted[window] & np.isfinite(times[window])]
    if not wanted.size:
        return math.nan
    return 100.0 * (float(wanted.mean()) - reference) / reference


def cumulative_unwanted(unwanted: np.ndarray, episodes: int) -> int | None:
    """Unwanted assemblies among the first ``episodes`` (None past the run)."""
    return None if episodes > len(unwanted) else int(unwanted[:episodes].sum())


def trial_metrics(times: np.ndarray, unwanted: np.ndarray, reference: float,
                  wall_time_s: float) -> dict[str, float | int | None]:
    """One trial's numbers (the table's columns)."""
    n = len(times)
    metrics: dict[str, float | int | None] = {
        f"gap_{a}_{b}": window_gap(times, unwanted, a, b, reference) for a, b in WINDOWS}
    for tail in TAILS:
        metrics[f"gap_last{tail}"] = window_gap(times, unwanted, n - tail + 1, n, reference) \
            if n >= tail else None
    for at in UNWANTED_AT:
        metrics[f"unwanted_{at}"] = cumulative_unwanted(unwanted, at)
    metrics["unwanted_total"] = int(unwanted.sum())
    metrics["s_per_episode"] = wall_time_s / n if n else None
    return metrics


def aggregate(per_seed: Sequence[dict[str, Any]]) -> dict[str, dict[str, float | None]]:
    """Mean and worst (largest) of each metric over seeds; NaN in any seed stays NaN (a seed
    without a wanted episode in a window fails it), None where a seed lacks the metric."""
    out: dict[str, dict[str, float | None]] = {"mean": {}, "worst": {}}
    for key in per_seed[0] if per_seed else ():
        values = [seed[key] for seed in per_seed]
        if any(v is None for v in values):
            out["mean"][key] = out["worst"][key] = None
            continue
        array = np.array(values, dtype=float)
        out["mean"][key] = float(array.mean())
        out["worst"][key] = float(array.max())
    return out


def verdicts(summary: dict[str, dict[str, float | None]],
             targets: Sequence[Target]) -> dict[str, bool | None]:
    """Pass/fail per target (None: the run does not reach the target's metric)."""
    result: dict[str, bool | None] = {}
    for target in targets:
        value = summary[target.over].get(target.metric)
        result[f"{target.metric} <= {target.limit:g} ({target.over})"] = \
            None if value is None else bool(value <= target.limit)  # NaN fails
    return result


# ------------------------------------------------------------------------- problems, runs


def problem_of(name: str) -> AssemblyProblem:
    """A suite entry, the scaling study's 48-task product, or a built-in problem."""
    if name == PRODUCT_48:
        return generate_product(n_tasks=48, seed=0)
    if name in ENTRIES:
        return load_entry(name)
    return load_problem(name)


def _recorded_reference(name: str, digest: str) -> dict[str, Any] | None:
    """The suite's table's or the scaling study's reference of this very problem file."""
    candidates = [(REFERENCE_TABLE / f"{name}.json", "result")]
    if name == PRODUCT_48:
        candidates.append((SCALING_RECORDS / "tasks-48" / "reference.json", "reference"))
    for path, key in candidates:
        try:
            record = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if record.get("problem_sha256") == digest and isinstance(record.get(key), dict):
            return {**record[key], "source": str(path.relative_to(ROOT))}
    return None


def reference_of(name: str, text: str, folder: Path) -> dict[str, Any]:
    """What gaps are measured against: ``value`` (the optimum, else the proven bound),
    ``against``, ``best_time`` and ``source``."""
    digest = hashlib.sha256(text.encode()).hexdigest()
    found = _recorded_reference(name, digest)
    cache = folder / "reference.json"
    if found is None and cache.is_file():
        cached = json.loads(cache.read_text(encoding="utf-8"))
        found = cached if cached.get("problem_sha256") == digest else None
    if found is None:
        solution = solve_reference(str(folder / "problem.toml"))
        found = {**solution.solve_dict(), "source": "solved here", "problem_sha256": digest}
        write_json(cache, found)
    optimal = found.get("optimal") is True
    value = found.get("time") if optimal else found.get("lower_bound")
    if not isinstance(value, int | float) or not value > 0:
        raise StudyError(f"{name}: no positive reference (status {found.get('status')!r})")
    return {"value": float(value), "against": "optimum" if optimal else "bound",
            "best_time": found.get("time"), "method": found.get("method"),
            "source": found["source"]}


def run_problem(name: str, group: Group, args: argparse.Namespace) -> dict[str, Any]:
    """Every trial of one problem (those complete before are kept) and its numbers."""
    folder = args.out / name
    problem = problem_of(name)
    text = problem_to_toml(problem)
    path = folder / "problem.toml"
    if not path.is_file() or path.read_text(encoding="utf-8") != text:
        write_atomically(path, text)
    reference = reference_of(name, text, folder)
    trials = [Trial(learner, group.setting, seed, args.episodes, str(path))
              for learner in args.learners for seed in range(args.seeds)]
    run_trials(trials, folder, args.jobs, run=run_trial)
    problem = load_problem(path)
    learners: dict[str, Any] = {}
    for learner in args.learners:
        per_seed = []
        for trial in (t for t in trials if t.algorithm == learner):
            log, _ = trial_paths(folder, trial)
            times, unwanted = recomputed(problem, read_rows(log))
            wall = float((read_record(log) or {}).get("wall_time_s", math.nan))
            per_seed.append({"seed": trial.seed,
                             **trial_metrics(times, unwanted, reference["value"], wall)})
        summary = aggregate([{k: v for k, v in s.items() if k != "seed"} for s in per_seed])
        signal = get_learner(learner).merged_hyperparameters().get("time_signal", "-")
        learners[learner] = {"time_signal": signal, "seeds": per_seed, **summary,
                             "pass": verdicts(summary, group.targets)}
    return {"tasks": problem.n_tasks, "setting": group.setting, "episodes": args.episodes,
            "reference": reference, "learners": learners}


def _cell(value: float | None, digits: int = 2) -> str:
    if value is None:
        return "-"
    return "no wanted" if math.isnan(value) else f"{value:.{digits}f}"


def table(results: dict[str, Any]) -> str:
    """The Markdown budget table: one row per problem and learner (mean over seeds, worst in
    brackets)."""
    header = ["problem", "tasks", "learner (signal)", "against", "gap 41-50 [%]",
              "gap 91-100 [%]", "gap 81-100 [%]", "gap 151-200 [%]", "gap last 50 [%]",
              "gap last 20 [%]", "unwanted 50/100/200", "s/episode", "targets"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, entry in results.items():
        for learner, r in entry["learners"].items():
            mean, worst = r["mean"], r["worst"]

            def both(key: str, digits: int = 2, mean: dict = mean, worst: dict = worst) -> str:
                return f"{_cell(mean.get(key), digits)} ({_cell(worst.get(key), digits)})"

            unwanted = "/".join(_cell(mean.get(f"unwanted_{at}"), 1) for at in UNWANTED_AT)
            passed = r["pass"].values()
            verdict = "-" if not passed or None in passed else \
                "pass" if all(passed) else "FAIL"
            cells = [name, str(entry["tasks"]), f"{learner} ({r['time_signal']})",
                     entry["reference"]["against"], both("gap_41_50"), both("gap_91_100"),
                     both("gap_81_100"), both("gap_151_200"), both("gap_last50"),
                     both("gap_last20"), unwanted,
                     both("s_per_episode", 3), verdict]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- command line


def _names(text: str) -> tuple[str, ...]:
    names = tuple(dict.fromkeys(part.strip() for part in text.split(",") if part.strip()))
    if not names:
        raise argparse.ArgumentTypeError("expected a comma-separated list of names")
    return names


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def parse_arguments(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The command line, checked: unknown groups, problems or learners exit with status 2."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--group", choices=sorted(GROUPS), default="25-60")
    parser.add_argument("--problems", type=_names, default=None,
                        help="suite entries (or product-48, airplane) instead of the group's; "
                             "the group's setting and targets stay")
    parser.add_argument("--seeds", type=_positive, default=None,
                        help="seeds 0..K-1 (default: the group's, 5; 20 for the airplane)")
    parser.add_argument("--episodes", type=_positive, default=None,
                        help="episodes per trial (default: the group's, 200; 300 airplane)")
    parser.add_argument("--learners", type=_names, default=LEARNERS)
    parser.add_argument("--jobs", type=_positive, default=1)
    parser.add_argument("--out", type=Path, default=Path("runs") / "bench-model-based")
    args = parser.parse_args(argv)
    group = GROUPS[args.group]
    args.problems = args.problems or group.problems
    for name in args.problems:
        if name not in ENTRIES and name not in (PRODUCT_48, AIRPLANE):
            parser.error(f"--problems: unknown problem {name!r} (a suite entry that "
                         "'hrc-asp problems' lists, product-48 or airplane)")
    known = learner_names("single")
    for name in args.learners:
        if name not in known:
            parser.error(f"--learners: unknown learner {name!r} (known: {', '.join(known)})")
    args.seeds = args.seeds or group.seeds
    args.episodes = args.episodes or group.episodes
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_arguments(argv)
    group = GROUPS[args.group]
    results_path = args.out / "results.json"
    results: dict[str, Any] = {}
    for name in args.problems:
        print(f"{name}: {len(args.learners)} learners x {args.seeds} seeds x {args.episodes} "
              f"episodes ({group.setting})", file=sys.stderr, flush=True)
        results[name] = run_problem(name, group, args)
        write_json(results_path, {"group": args.group, "problems": results})
    text = table(results)
    write_atomically(args.out / "table.md", text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
