"""The study's numbers: per-trial metrics against the exact optimum, summarized over seeds."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hrc_asp.policies import ALGORITHMS, PAPER_ALGORITHMS
from hrc_asp.problem.io import load_problem
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.solver import dp

#: Episodes averaged for the "final" assembly time and for the moving average.
WINDOW = 100
#: "Near optimal": the moving average within this fraction of the optimum.
NEAR = 0.01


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


@dataclass(frozen=True)
class TrialMetrics:
    """One trial's numbers (see :func:`trial_metrics`)."""

    final_time: float  # mean deterministic time of the last WINDOW finished episodes
    gap_percent: float  # of final_wanted_time to the optimum (the best wanted time)
    unwanted: int  # cumulative unwanted (finished) assemblies
    unfinished: int  # episodes cut off before the assembly was finished
    episodes_to_near: int | None  # first episode whose moving average is within NEAR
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
    average = moving_average(times) if times.size else times
    full = np.arange(average.size) >= WINDOW - 1  # a full window only
    near = np.flatnonzero(full & (average <= optimum * (1 + NEAR)))
    episode_of_finished = np.flatnonzero(log.finished)
    return TrialMetrics(
        final_time=final,
        gap_percent=100.0 * (final_wanted - optimum) / optimum,
        unwanted=int((log.unwanted & log.finished).sum()),
        unfinished=int((~log.finished).sum()),
        episodes_to_near=int(episode_of_finished[near[0]]) + 1 if near.size else None,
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
    episodes_to_near: tuple[float, float] | None  # over the seeds that got there
    reached_near: int
    invalid_actions: int
    final_unwanted: tuple[float, float]
    final_wanted_time: tuple[float, float]  # NaN if a seed had no wanted final episode


def _mean_std(values: list[float]) -> tuple[float, float]:
    array = np.asarray(values, dtype=np.float64)
    return float(array.mean()), float(array.std(ddof=0))


def summarize(logs: list[TrialLog], optimum: float) -> list[Summary]:
    """One :class:`Summary` per (algorithm, setting): the paper's algorithms first, then the
    others in registry order (unknown names last), deterministic before stochastic."""
    groups: dict[tuple[str, str], list[TrialMetrics]] = {}
    for log in logs:
        groups.setdefault((log.algorithm, log.setting), []).append(trial_metrics(log, optimum))
    order = list(dict.fromkeys([*PAPER_ALGORITHMS, *ALGORITHMS]))
    rank = {name: n for n, name in enumerate(order)}
    summaries = []
    for (algorithm, setting), metrics in sorted(groups.items(), key=lambda item: (
            rank.get(item[0][0], len(rank)), item[0][0], item[0][1] != "deterministic",
            item[0][1])):
        reached = [m.episodes_to_near for m in metrics if m.episodes_to_near is not None]
        summaries.append(Summary(
            algorithm, setting, len(metrics),
            _mean_std([m.final_time for m in metrics]),
            _mean_std([m.gap_percent for m in metrics]),
            _mean_std([m.unwanted for m in metrics]),
            _mean_std([m.unfinished for m in metrics]),
            _mean_std(reached) if reached else None,
            len(reached),
            sum(m.invalid_actions for m in metrics),
            _mean_std([m.final_unwanted for m in metrics]),
            _mean_std([m.final_wanted_time for m in metrics]),
        ))
    return summaries
