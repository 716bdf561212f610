"""The paper's study: algorithms x settings x seeds x episodes, in parallel, resumable.

Each trial (one algorithm, one setting, one seed) writes its episode log as CSV and then a
small JSON file that marks it complete, with the log's length and SHA-256; both are written
atomically (temporary file, then rename). A rerun skips every trial whose JSON matches the
requested configuration and whose log is the one recorded (any other is trained again), so an
interrupted study resumes, and since a trial's numbers depend only on its own seed, the final
results equal an uninterrupted run's byte for byte.
"""

from __future__ import annotations

import csv
import functools
import hashlib
import io
import json
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from hrc_asp.experiments.parallel import run_parallel
from hrc_asp.experiments.results import log_matches_record, reference_solution, signature_of
from hrc_asp.output import write_atomically
from hrc_asp.policies import PAPER_ALGORITHMS, get_algorithm
from hrc_asp.problem.io import load_problem, problem_to_dict
from hrc_asp.seeding import check_seeds

SETTINGS = ("deterministic", "stochastic")
LOG_COLUMNS = ("algorithm", "setting", "seed", "episode", "sequence", "assembly_time",
               "deterministic_time", "unwanted", "finished", "steps", "invalid_actions",
               "reward")
#: Slowest first, so the pool's last trials are short ones.
_COST_ORDER = ("rainbow", "rainbow-masked", "a2c", "ppo", "dqn", "qlearning", "greedy", "random")


@dataclass(frozen=True)
class Trial:
    """One training run of the study."""

    algorithm: str
    setting: str
    seed: int
    episodes: int
    problem: str
    hyperparameters: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)
    observe_history: bool = False  # the environment's observe_history (last task, broken rule)

    @property
    def name(self) -> str:
        suffix = "-history" if self.observe_history else ""
        return f"{self.algorithm}{suffix}-{self.setting}-seed{self.seed:02d}"

    def signature_facts(self) -> dict[str, Any]:
        """Everything that decides the trial's numbers, as JSON-ready data.

        The hyperparameters are the trainer's defaults with the study's over them, so changing
        a default makes a result stale too; the trainer's code counts through its registry
        ``version``. The package's own version is left out on purpose: it changes with every
        release, also those that change no number, and stays the same while the code changes
        between releases, so it would rerun good results and keep stale ones.
        """
        algorithm = get_algorithm(self.algorithm)
        # Robot, human and ergonomic data do not change single-agent numbers.
        problem = problem_to_dict(load_problem(self.problem).without_team_data())
        facts: dict[str, Any] = {
            "algorithm": self.algorithm, "version": algorithm.version, "setting": self.setting,
            "seed": self.seed, "episodes": self.episodes, "problem": problem,
            "hyperparameters": algorithm.merged_hyperparameters(self.hyperparameters)}
        if self.observe_history:
            facts["observe_history"] = True
        return facts

    def signature(self) -> str:
        """Hash of :meth:`signature_facts` (a result with another signature is rerun)."""
        return signature_of(self.signature_facts())


@dataclass(frozen=True)
class StudyConfig:
    """Which part of the study to run."""

    algorithms: tuple[str, ...] = PAPER_ALGORITHMS
    settings: tuple[str, ...] = SETTINGS
    seeds: tuple[int, ...] = tuple(range(20))
    episodes: int = 10_000
    problem: str = "airplane"
    observe_history: bool = False

    def __post_init__(self) -> None:
        for name in self.algorithms:
            get_algorithm(name)
        for setting in self.settings:
            if setting not in SETTINGS:
                raise ValueError(f"unknown setting {setting!r} (known: {', '.join(SETTINGS)})")
        if not self.seeds:
            raise ValueError("at least one seed is needed")
        check_seeds(self.seeds)
        if self.episodes < 100:
            raise ValueError(f"episodes must be at least 100 (the report averages the last 100),"
                             f" got {self.episodes}")

    def trials(self) -> list[Trial]:
        order = {name: n for n, name in enumerate(_COST_ORDER)}
        algorithms = sorted(self.algorithms, key=lambda a: order.get(a, -1))
        return [Trial(a, s, seed, self.episodes, self.problem, get_algorithm(a).hyperparameters(),
                      self.observe_history)
                for a in algorithms for s in self.settings for seed in self.seeds]


#: ``hrc-asp reproduce --quick``: every algorithm of the paper, 3 seeds, 1000 episodes.
QUICK = StudyConfig(seeds=(0, 1, 2), episodes=1000)


def trial_paths(out: Path, trial: Trial) -> tuple[Path, Path]:
    folder = out / "trials"
    return folder / f"{trial.name}.csv", folder / f"{trial.name}.json"


def is_complete(out: Path, trial: Trial) -> bool:
    """Whether the trial's result is on disk, made with the same configuration, and its log is
    the one recorded (length and checksum)."""
    log, meta = trial_paths(out, trial)
    try:
        record = json.loads(meta.read_text())
    except (OSError, ValueError):
        return False
    return (isinstance(record, dict)
            and record.get("signature") == trial.signature()
            and record.get("rows") == trial.episodes and log_matches_record(log, record))


def _make_env(problem: str, stochastic: bool, invalid_action: str,
              observe_history: bool = False) -> Any:
    from hrc_asp.envs import AssemblySequenceEnv

    return AssemblySequenceEnv(problem, stochastic=stochastic, invalid_action=invalid_action,
                               observe_history=observe_history)


def _versions() -> dict[str, str]:
    """Versions of this package and the libraries behind the trainers (for the record only)."""
    from importlib import metadata

    versions = {}
    for name in ("hrc-asp", "numpy", "torch", "stable-baselines3", "sb3-contrib", "gymnasium"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return versions


def run_trial(trial: Trial, out: Path, progress: Any = None) -> dict[str, Any]:
    """Train one trial and write its log and completion record; return the record."""
    import torch

    torch.set_num_threads(1)  # one worker per core; more threads only fight each other
    algorithm = get_algorithm(trial.algorithm)
    factory = functools.partial(_make_env, trial.problem, trial.setting == "stochastic",
                                algorithm.invalid_action, trial.observe_history)
    start = time.perf_counter()
    result = algorithm.load_trainer()(factory, trial.seed, trial.episodes,
                                      dict(trial.hyperparameters), progress)
    wall = time.perf_counter() - start
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=LOG_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for record in result.records:
        writer.writerow({"algorithm": trial.algorithm, "setting": trial.setting,
                         "seed": trial.seed, **record.as_row()})
    log, meta = trial_paths(out, trial)
    data = buffer.getvalue().encode("utf-8")
    write_atomically(log, data)
    summary = {"trial": asdict(trial), "signature": trial.signature(), "wall_time_s": wall,
               "episodes": len(result.records), "hyperparameters": result.hyperparameters,
               "rows": len(result.records), "sha256": hashlib.sha256(data).hexdigest(),
               "versions": _versions()}
    write_atomically(meta, json.dumps(summary, indent=2, default=str) + "\n")
    return summary


def run_study(config: StudyConfig, out: Path, jobs: int | None = None,
              on_done: Callable[[Trial, dict[str, Any] | None], None] | None = None,
              ) -> dict[str, Any]:
    """Run every trial of ``config`` not already complete in ``out``; return timing facts.

    ``on_done(trial, summary)`` is called after each trial (``summary`` is None for a trial
    that was already complete), e.g. to advance a progress bar.
    """
    # The report measures against the exact optimum: a problem the solver refuses fails here,
    # in one line, before any training.
    reference_solution(config.problem)
    out.mkdir(parents=True, exist_ok=True)
    trials = config.trials()
    pending = [t for t in trials if not is_complete(out, t)]
    for t in trials:
        if t not in pending and on_done is not None:
            on_done(t, None)
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(pending) or 1))
    start = time.perf_counter()
    if pending:
        if jobs == 1:
            for trial in pending:
                summary = run_trial(trial, out)
                if on_done is not None:
                    on_done(trial, summary)
        else:
            run_parallel(functools.partial(run_trial, out=out), pending, jobs, on_done)
    wall = time.perf_counter() - start
    facts = {"config": asdict(config), "trials": len(trials), "ran": len(pending),
             "jobs": jobs, "wall_time_s": wall}
    write_atomically(out / "study.json", json.dumps(facts, indent=2) + "\n")
    return facts
