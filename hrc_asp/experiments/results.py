"""Study results: reading trial logs and the summary metrics of SPEC §5."""

from __future__ import annotations

import csv
import hashlib
import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hrc_asp.output import terminal_safe
from hrc_asp.problem.model import AssemblyProblem

if TYPE_CHECKING:
    from hrc_asp.solver.dp import Solution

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


def signature_of(facts: dict[str, Any]) -> str:
    """16 hex digits of the SHA-256 of ``facts`` as JSON with sorted keys."""
    payload = json.dumps(facts, sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


def read_trial(path: Path) -> TrialLog:
    """Read one trial CSV written by :func:`hrc_asp.experiments.study.run_trial`."""
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        raise ValueError(f"{path}: no episodes")

    def column(name: str, kind: type) -> np.ndarray:
        if kind is bool:
            return np.array([r[name] == "True" for r in rows])
        return np.array([kind(r[name]) for r in rows])

    return TrialLog(rows[0]["algorithm"], rows[0]["setting"], int(rows[0]["seed"]),
                    column("assembly_time", float), column("deterministic_time", float),
                    column("unwanted", bool), column("finished", bool),
                    column("invalid_actions", int))


def log_matches_record(log: Path, record: dict[str, Any]) -> bool:
    """Whether ``log`` is the file its trial record describes (``rows`` episodes, ``sha256``)."""
    rows, digest = record.get("rows"), record.get("sha256")
    if not isinstance(rows, int) or not isinstance(digest, str):
        return False
    try:
        data = log.read_bytes()
    except OSError:
        return False
    return data.count(b"\n") == rows + 1 and hashlib.sha256(data).hexdigest() == digest


def _recorded_trial(path: Path) -> TrialLog | None:
    """The log at ``path`` if its JSON record beside it vouches for it, else None."""
    try:
        record = json.loads(path.with_suffix(".json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or "trial" not in record:
        return None
    if "sha256" in record and not log_matches_record(path, record):
        return None
    try:
        log = read_trial(path)
    except (OSError, ValueError, KeyError, csv.Error):
        return None
    # A record written before logs were checksummed: at least the length must agree.
    if "sha256" not in record and record.get("episodes") != log.assembly_time.size:
        return None
    return log


def recorded_trials(folder: Path) -> tuple[list[TrialLog], list[str]]:
    """Every recorded trial log in ``folder/trials`` (sorted by file name), and the names of
    the CSV files that are not one (no record beside it, another file than recorded,
    unreadable), which are left out."""
    logs, ignored = [], []
    for path in sorted((folder / "trials").glob("*.csv")):
        log = _recorded_trial(path)
        if log is None:
            ignored.append(terminal_safe(path.name))
        else:
            logs.append(log)
    return logs, ignored


def ignored_note(ignored: list[str]) -> str:
    """One line naming files left out as not recorded trials (the first five)."""
    shown = ", ".join(ignored[:5]) + (f" and {len(ignored) - 5} more" if len(ignored) > 5 else "")
    return f"ignored {len(ignored)} file(s) that are not recorded trials of this study: {shown}"


def read_trials(folder: Path) -> list[TrialLog]:
    """:func:`recorded_trials`' logs; one warning names the files left out, if any."""
    logs, ignored = recorded_trials(folder)
    if ignored:
        warnings.warn(f"{terminal_safe(str(folder / 'trials'))}: {ignored_note(ignored)}",
                      stacklevel=2)
    return logs


def reference_solution(problem: str | Path | AssemblyProblem) -> Solution:
    """The exact solver's :class:`~hrc_asp.solver.dp.Solution` that results are measured against
    (raises :class:`~hrc_asp.solver.dp.SolverLimitError` for a problem too large for it)."""
    from hrc_asp.problem.io import load_problem
    from hrc_asp.solver.dp import solve

    return solve(load_problem(problem))


def reference_optimum(solution: Solution) -> float:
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
    final_time: float  # mean deterministic time of the last WINDOW finished episodes
    gap_percent: float  # of final_wanted_time to the optimum (the best wanted time)
    unwanted: int  # cumulative unwanted (finished) assemblies
    unfinished: int  # episodes cut off before the assembly was finished
    episodes_to_near: int | None  # first episode whose moving average is within NEAR
    invalid_actions: int
    final_unwanted: int  # unwanted among the last WINDOW finished episodes
    final_wanted_time: float  # mean time of the wanted ones among them (NaN: none)


def trial_metrics(log: TrialLog, optimum: float) -> TrialMetrics:
    """SPEC §5's numbers for one trial, against the exact optimum ``optimum``.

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
    from hrc_asp.policies import ALGORITHMS, PAPER_ALGORITHMS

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
