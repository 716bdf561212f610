"""The study's numbers: per-trial metrics against the exact optimum, summarized over seeds."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from hrc_asp.errors import ConfigurationError
from hrc_asp.policies.registry import PAPER_ALGORITHMS, learner_names
from hrc_asp.problem.io import load_problem
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.solver import dp

#: Episodes averaged for the "final" assembly time and for the time figures' mean.
WINDOW = 100
#: "Near optimal": within this fraction of the optimum.
NEAR = 0.01
#: Finished episodes averaged for the gap at a budget (the last ones before it).
BUDGET_WINDOW = 20
#: Consecutive episodes whose mean must be near the optimum for a trial to count as settled
#: there: the budget curves' window, small enough for a budget of a hundred episodes.
SETTLE_WINDOW = BUDGET_WINDOW


@dataclass
class TrialLog:
    """One trial's per-episode columns as arrays (episode order)."""

    algorithm: str
    setting: str
    seed: int
    assembly_time: np.ndarray
    deterministic_time: np.ndarray
    unwanted: np.ndarray
    finished: np.ndarray
    invalid_actions: np.ndarray


def reference_solution(problem: str | Path | AssemblyProblem) -> dp.Solution:
    """The exact solver's :class:`~hrc_asp.solver.dp.Solution` that results are measured against
    (raises :class:`~hrc_asp.errors.SolverLimitError` for a problem too large for it)."""
    return dp.solve(load_problem(problem))


def reference_optimum(solution: dp.Solution) -> float:
    """The optimum gaps are measured against: the best wanted time (else the best time)."""
    if solution.best_wanted_time is not None:
        return float(solution.best_wanted_time)
    return float(solution.optimal_time)


def finished_times(log: TrialLog) -> np.ndarray:
    """Deterministic times of the finished episodes (cut-off ones have no full time)."""
    return log.deterministic_time[log.finished]


def moving_average(values: np.ndarray, window: int = WINDOW) -> np.ndarray:
    """Trailing mean over up to ``window`` values (shorter at the start)."""
    cumulative = np.concatenate(([0.0], np.cumsum(values, dtype=np.float64)))
    ends = np.arange(1, values.size + 1)
    starts = np.maximum(0, ends - window)
    return (cumulative[ends] - cumulative[starts]) / (ends - starts)


def settled_episode(log: TrialLog, optimum: float, window: int = SETTLE_WINDOW,
                    near: float = NEAR) -> int | None:
    """The first episode (1-based) from which on every episode is finished and wanted and
    every ``window`` consecutive episodes have a mean deterministic time within ``near`` of
    ``optimum``; None if there is none with ``window`` episodes after it (see
    :func:`settled_definition`).

    A cut-off or unwanted episode later on means the trial had not settled before it; the
    window lets a single exploring episode a few percent off pass, but not a lasting gap.
    """
    good = log.finished & ~log.unwanted
    episodes = good.size
    if episodes < window:
        return None
    bad = np.flatnonzero(~good)
    clean = int(bad[-1]) + 1 if bad.size else 0  # every episode from here on is good
    if clean > episodes - window:
        return None
    means = sliding_window_view(log.deterministic_time[clean:], window).mean(axis=1)
    far = np.flatnonzero(means > optimum * (1 + near))
    start = clean + (int(far[-1]) + 1 if far.size else 0)
    return start + 1 if start <= episodes - window else None


def settled_definition(reference: str = "the optimum") -> str:
    """The sentence that says in a report what :func:`settled_episode` is."""
    return (f"Settled within {100 * NEAR:g} %: the first episode from which on every episode "
            f"is finished and wanted and every {SETTLE_WINDOW} consecutive episodes have a "
            f"mean deterministic time within {100 * NEAR:g} % of {reference}, so that one "
            f"exploring episode a few percent off passes but a lasting gap, an unwanted or a "
            f"cut-off assembly does not (mean over the "
            f"seeds that settled, how many in brackets; never: none did, or not "
            f"{SETTLE_WINDOW} episodes before the run ended).")


@dataclass(frozen=True)
class TrialMetrics:
    """One trial's numbers (see :func:`trial_metrics`)."""

    final_time: float  # mean deterministic time of the last WINDOW finished episodes
    gap_percent: float  # of final_wanted_time to the optimum (the best wanted time)
    unwanted: int  # cumulative unwanted (finished) assemblies
    unfinished: int  # episodes cut off before the assembly was finished
    settled_episode: int | None  # see settled_episode(); None: it never settled
    invalid_actions: int
    final_unwanted: int  # unwanted among the last WINDOW finished episodes
    final_wanted_time: float  # mean time of the wanted ones among them (NaN: none)


def trial_metrics(log: TrialLog, optimum: float) -> TrialMetrics:
    """The study's numbers for one trial, against the exact optimum ``optimum``.

    The gap compares like with like: the optimum is the best *wanted* time, so the gap is of
    the final time of the wanted episodes (an unwanted sequence may be quicker than it).
    """
    times = finished_times(log)
    last, last_unwanted = times[-WINDOW:], log.unwanted[log.finished][-WINDOW:]
    final = float(last.mean()) if last.size else math.nan
    wanted = last[~last_unwanted]
    final_wanted = float(wanted.mean()) if wanted.size else math.nan
    return TrialMetrics(
        final_time=final,
        gap_percent=100.0 * (final_wanted - optimum) / optimum,
        unwanted=int((log.unwanted & log.finished).sum()),
        unfinished=int((~log.finished).sum()),
        settled_episode=settled_episode(log, optimum),
        invalid_actions=int(log.invalid_actions.sum()),
        final_unwanted=int(last_unwanted.sum()),
        final_wanted_time=final_wanted,
    )


@dataclass(frozen=True)
class Summary:
    """Mean and standard deviation over seeds of one algorithm in one setting."""

    algorithm: str
    setting: str
    seeds: int
    final_time: tuple[float, float]
    gap_percent: tuple[float, float]
    unwanted: tuple[float, float]
    unfinished: tuple[float, float]
    settled_episode: tuple[float, float] | None  # over the seeds that settled
    settled_seeds: int
    invalid_actions: int
    final_unwanted: tuple[float, float]
    final_wanted_time: tuple[float, float]  # NaN if a seed had no wanted final episode


def _mean_std(values: list[float]) -> tuple[float, float]:
    array = np.asarray(values, dtype=np.float64)
    return float(array.mean()), float(array.std(ddof=0))


def report_order(key: tuple[str, str]) -> tuple[int, str, bool, str]:
    """Sort key of an (algorithm, setting) pair in the report: the paper's algorithms first,
    then the others in registry order (unknown names last), deterministic before stochastic."""
    order = list(dict.fromkeys([*PAPER_ALGORITHMS, *learner_names()]))
    rank = {name: n for n, name in enumerate(order)}
    algorithm, setting = key
    return rank.get(algorithm, len(rank)), algorithm, setting != "deterministic", setting


def summarize(logs: list[TrialLog], optimum: float) -> list[Summary]:
    """One :class:`Summary` per (algorithm, setting), in :func:`report_order`."""
    groups: dict[tuple[str, str], list[TrialMetrics]] = {}
    for log in logs:
        groups.setdefault((log.algorithm, log.setting), []).append(trial_metrics(log, optimum))
    summaries = []
    for (algorithm, setting), metrics in sorted(groups.items(),
                                                key=lambda item: report_order(item[0])):
        settled = [m.settled_episode for m in metrics if m.settled_episode is not None]
        summaries.append(Summary(
            algorithm, setting, len(metrics),
            _mean_std([m.final_time for m in metrics]),
            _mean_std([m.gap_percent for m in metrics]),
            _mean_std([m.unwanted for m in metrics]),
            _mean_std([m.unfinished for m in metrics]),
            _mean_std(settled) if settled else None,
            len(settled),
            sum(m.invalid_actions for m in metrics),
            _mean_std([m.final_unwanted for m in metrics]),
            _mean_std([m.final_wanted_time for m in metrics]),
        ))
    return summaries


# ------------------------------------------------------------------ budget curves

#: Episode budgets of the budget table: how near the optimum, and at how many unwanted
#: assemblies, each algorithm is after this many episodes (those a study reaches).
BUDGETS = (50, 100, 200, 500, 1000, 10_000)


@dataclass(frozen=True)
class BudgetPoint:
    """One trial's numbers after its first ``budget`` episodes (see :func:`trial_budgets`)."""

    budget: int
    gap_percent: float  # of the wanted mean of the last BUDGET_WINDOW finished ones (NaN: none)
    unwanted: int  # unwanted finished assemblies among the first ``budget`` episodes


def trial_budgets(log: TrialLog, optimum: float,
                  budgets: tuple[int, ...] = BUDGETS) -> list[BudgetPoint]:
    """The gap and the cumulative unwanted of one trial at each budget it reaches.

    The definitions are :func:`trial_metrics`' applied to the first ``budget`` episodes, with
    a window of :data:`BUDGET_WINDOW` instead of :data:`WINDOW`: the last
    ``BUDGET_WINDOW`` *finished* episodes among them (cut-off ones have no full time; fewer
    if fewer finished), the mean deterministic time of the *wanted* ones among those, and its
    gap to ``optimum`` (the best wanted time) in percent, NaN if none of them was wanted.
    Unwanted counts the finished unwanted assemblies. A budget past the log's episodes is
    left out; budgets are taken in increasing order.
    """
    if any(budget < 1 for budget in budgets):
        raise ConfigurationError(f"budgets must be at least 1 episode, got {list(budgets)}")
    points = []
    for budget in sorted(set(budgets)):
        if budget > log.deterministic_time.size:
            continue
        finished = log.finished[:budget]
        times = log.deterministic_time[:budget][finished][-BUDGET_WINDOW:]
        unwanted = log.unwanted[:budget][finished][-BUDGET_WINDOW:]
        wanted = times[~unwanted]
        mean = float(wanted.mean()) if wanted.size else math.nan
        points.append(BudgetPoint(budget, 100.0 * (mean - optimum) / optimum,
                                  int((log.unwanted[:budget] & finished).sum())))
    return points


def budget_gap_curve(log: TrialLog, optimum: float, window: int = BUDGET_WINDOW) -> np.ndarray:
    """:func:`trial_budgets`' gap at every episode: entry ``e - 1`` is the gap after the first
    ``e`` episodes (NaN where the window holds no wanted episode)."""
    finished = log.finished
    wanted = ~log.unwanted[finished]
    values = np.where(wanted, log.deterministic_time[finished], 0.0)
    sums = np.concatenate(([0.0], np.cumsum(values, dtype=np.float64)))
    counts = np.concatenate(([0], np.cumsum(wanted)))
    ends = np.cumsum(finished)  # finished episodes among the first e
    starts = np.maximum(0, ends - window)
    n = counts[ends] - counts[starts]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n > 0, (sums[ends] - sums[starts]) / n, np.nan)
    return 100.0 * (mean - optimum) / optimum


def cumulative_unwanted(log: TrialLog) -> np.ndarray:
    """Unwanted finished assemblies up to each episode."""
    return np.cumsum(log.unwanted & log.finished)


@dataclass(frozen=True)
class BudgetSummary:
    """Mean and standard deviation over seeds of one algorithm in one setting at one budget."""

    algorithm: str
    setting: str
    seeds: int
    budget: int
    gap_percent: tuple[float, float]  # NaN if a seed had no wanted episode in its window
    unwanted: tuple[float, float]


def summarize_budgets(logs: list[TrialLog], optimum: float,
                      budgets: tuple[int, ...] = BUDGETS) -> list[BudgetSummary]:
    """One :class:`BudgetSummary` per (algorithm, setting) and budget, in :func:`report_order`
    and budget order; a budget only where every seed of the group reached it."""
    groups: dict[tuple[str, str], list[list[BudgetPoint]]] = {}
    for log in logs:
        groups.setdefault((log.algorithm, log.setting), []).append(
            trial_budgets(log, optimum, budgets))
    summaries = []
    for (algorithm, setting), trials in sorted(groups.items(),
                                               key=lambda item: report_order(item[0])):
        for n in range(min(len(points) for points in trials)):
            at = [points[n] for points in trials]
            summaries.append(BudgetSummary(
                algorithm, setting, len(at), at[0].budget,
                _mean_std([p.gap_percent for p in at]), _mean_std([p.unwanted for p in at])))
    return summaries
