"""The paper's study: algorithms x settings x seeds x episodes, in parallel, resumable.

Each trial (one algorithm, one setting, one seed) is one training run whose episode log and
record :mod:`hrc_asp.experiments.runner` writes, skips when complete and reads back.
"""

from __future__ import annotations

import contextlib
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from importlib import metadata
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from hrc_asp.errors import ConfigurationError, StudyError
from hrc_asp.experiments.metrics import TrialLog, reference_solution
from hrc_asp.experiments.runner import (
    Backend,
    TrialOutput,
    ignored_note,
    read_rows,
    recorded_logs,
    run_trials,
    signature_of,
    write_json,
    write_trial,
)
from hrc_asp.output import terminal_safe
from hrc_asp.policies.episode_log import LOG_COLUMNS, log_rows
from hrc_asp.policies.registry import (
    PAPER_ALGORITHMS,
    get_learner,
    learner_entry,
    learner_names,
    slowest_first,
)
from hrc_asp.policies.telemetry import Telemetry, require_tensorboard, run_folder
from hrc_asp.policies.training import SETTINGS, check_setting
from hrc_asp.problem.io import load_problem, problem_to_dict
from hrc_asp.seeding import check_seeds


def _versions() -> dict[str, str]:
    """Versions of this package and the libraries behind the learners (for the record only)."""
    versions = {}
    for name in ("hrc-asp", "numpy", "torch", "stable-baselines3", "sb3-contrib", "gymnasium"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return versions


@dataclass(frozen=True)
class Trial:
    """One training run of the study (a :class:`~hrc_asp.experiments.runner.Trial`)."""

    columns: ClassVar[tuple[str, ...]] = LOG_COLUMNS

    algorithm: str
    setting: str
    seed: int
    episodes: int
    problem: str
    #: Over the learner's defaults (:meth:`~hrc_asp.policies.learner.Learner.defaults`).
    hyperparameters: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)
    observe_history: bool = False  # the environment's observe_history (last task, broken rule)
    #: The TensorBoard folder of the study (None: no telemetry); not part of the signature nor
    #: the record: it changes no number.
    tensorboard: str | None = field(default=None, compare=False)

    @property
    def name(self) -> str:
        return f"{self.learner}-{self.setting}-seed{self.seed:02d}"

    @property
    def learner(self) -> str:
        """The algorithm, marked when the environment observes the history."""
        return self.algorithm + ("-history" if self.observe_history else "")

    def telemetry_folder(self) -> Path | None:
        """Where the trial's TensorBoard events go: ``<tensorboard>/<learner>/<setting>/
        seed<k>`` (None without a TensorBoard folder)."""
        if self.tensorboard is None:
            return None
        return run_folder(self.tensorboard, self.learner, self.setting, self.seed)

    @property
    def expected_rows(self) -> int:
        """One log row per episode."""
        return self.episodes

    def signature_facts(self) -> dict[str, Any]:
        """Everything that decides the trial's numbers, as JSON-ready data.

        The hyperparameters are the learner's defaults with the trial's over them, so changing
        a default makes a result stale too; the learner's code counts through its ``version``.
        The package's own version is left out on purpose: it changes with every release, also
        those that change no number, and stays the same while the code changes between
        releases, so it would rerun good results and keep stale ones.
        """
        learner = get_learner(self.algorithm)
        # Robot, human and ergonomic data do not change single-agent numbers.
        problem = problem_to_dict(load_problem(self.problem).without_team_data())
        facts: dict[str, Any] = {
            "algorithm": self.algorithm, "version": learner.version, "setting": self.setting,
            "seed": self.seed, "episodes": self.episodes, "problem": problem,
            "hyperparameters": learner.merged_hyperparameters(self.hyperparameters)}
        if self.observe_history:
            facts["observe_history"] = True
        return facts

    def signature(self) -> str:
        """Hash of :meth:`signature_facts` (a result with another signature is rerun)."""
        return signature_of(self.signature_facts())

    def identity(self) -> dict[str, Any]:
        """The record's first field: the trial itself (its TensorBoard folder left out)."""
        trial = asdict(self)
        trial.pop("tensorboard")
        return {"trial": trial}

    def produce(self, out: Path | None = None, progress: Any = None) -> TrialOutput:
        """Train the trial's algorithm; its episode log and the record's fields.

        :param out: the results folder (unused: a trial keeps no files beside its log).
        :param progress: passed to the learner (e.g. a progress bar it advances per episode).
        """
        import torch

        torch.set_num_threads(1)  # one worker per core; more threads only fight each other
        cls = get_learner(self.algorithm)
        learner = cls(self.problem, self.seed, **self.hyperparameters,
                      env_kwargs=cls.setting_env_kwargs(check_setting(self.setting),
                                                        {"observe_history": self.observe_history}))
        folder = self.telemetry_folder()
        start = time.perf_counter()
        with contextlib.nullcontext() if folder is None else Telemetry(folder) as telemetry:
            result = learner.learn(self.episodes, progress=progress, telemetry=telemetry)
        wall = time.perf_counter() - start
        rows = log_rows(result.records, self.algorithm, self.setting, self.seed)
        return TrialOutput(rows, before={"wall_time_s": wall, "episodes": len(result.records),
                                         "hyperparameters": result.hyperparameters},
                           after={"versions": _versions()})


@dataclass(frozen=True)
class StudyConfig:
    """Which part of the study to run."""

    algorithms: tuple[str, ...] = PAPER_ALGORITHMS
    settings: tuple[str, ...] = SETTINGS
    seeds: tuple[int, ...] = tuple(range(20))
    episodes: int = 10_000
    problem: str = "airplane"
    observe_history: bool = False
    #: Hyperparameters over each algorithm's defaults, the same for every algorithm of the
    #: study; part of each trial's signature.
    hyperparameters: dict[str, Any] = field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        for name in self.algorithms:
            if learner_entry(name).agents != "single":  # an unknown name raises too
                raise ConfigurationError(f"{name} is not a single-agent learner; the study "
                                         f"runs {', '.join(learner_names('single'))}")
            # Unknown keys and values of the wrong type raise here, before any trial. (Without
            # overrides there is nothing to check, and the check imports the learner, torch
            # included.)
            if self.hyperparameters:
                get_learner(name).merged_hyperparameters(self.hyperparameters)
        for setting in self.settings:
            if setting not in SETTINGS:
                raise ConfigurationError(f"unknown setting {setting!r} (known: "
                                         f"{', '.join(SETTINGS)})")
        if not self.seeds:
            raise ConfigurationError("at least one seed is needed")
        check_seeds(self.seeds)
        if self.episodes < 100:
            raise ConfigurationError(f"episodes must be at least 100 (the report averages the "
                                     f"last 100), got {self.episodes}")

    def trials(self) -> list[Trial]:
        """Every trial, the slowest learners' first (so the pool's last trials are short)."""
        return [Trial(a, s, seed, self.episodes, self.problem, dict(self.hyperparameters),
                      self.observe_history)
                for a in slowest_first(self.algorithms) for s in self.settings
                for seed in self.seeds]


#: ``hrc-asp reproduce --quick``: every algorithm of the paper, 3 seeds, 1000 episodes.
QUICK = StudyConfig(seeds=(0, 1, 2), episodes=1000)


def run_trial(trial: Trial, out: Path, progress: Any = None) -> dict[str, Any]:
    """Train one trial and write its log and completion record; return the record."""
    return write_trial(out, trial, trial.produce(out, progress))


def check_telemetry_backend(backend: Backend, address: str | None) -> None:
    """Refuse telemetry on a Ray cluster: events are written where a trial runs and are not
    sent back with its files."""
    if backend == "ray" and address is not None:
        raise ConfigurationError("--tensorboard writes each trial's events on the machine "
                                 "that runs it: not with --address (a Ray cluster); use a "
                                 "local Ray (no --address) or the local pool")


def run_study(config: StudyConfig, out: Path, jobs: int | None = None,
              on_done: Callable[[Trial, dict[str, Any] | None], None] | None = None,
              backend: Backend = "local", address: str | None = None,
              tensorboard: str | Path | None = None) -> dict[str, Any]:
    """Run every trial of ``config`` not already complete in ``out``; return timing facts.

    ``on_done(trial, summary)`` is called after each trial (``summary`` is None for a trial
    that was already complete), e.g. to advance a progress bar. ``backend`` and ``address``:
    as for :func:`~hrc_asp.experiments.runner.run_trials`. ``tensorboard``: a folder for each
    trial run's TensorBoard events (:meth:`Trial.telemetry_folder`; the logs are the same
    without).
    """
    # The report measures against the exact optimum: a problem the solver refuses fails here,
    # in one line, before any training.
    reference_solution(config.problem)
    trials = config.trials()
    if tensorboard is not None:
        require_tensorboard()
        check_telemetry_backend(backend, address)
        root = str(Path(tensorboard).resolve())  # an absolute path for the worker processes
        trials = [replace(trial, tensorboard=root) for trial in trials]
    ran = run_trials(trials, out, jobs, on_done, run=run_trial, backend=backend,
                     address=address)
    facts = {"config": asdict(config), "trials": len(trials), "ran": ran.ran, "jobs": ran.jobs,
             "wall_time_s": ran.wall_time_s}
    write_json(out / "study.json", facts)
    return facts


def _trial_log(path: Path, rows: list[dict[str, str]]) -> TrialLog:
    """One trial's rows as arrays (raises StudyError for a log without episodes)."""
    if not rows:
        raise StudyError(f"{path}: no episodes")

    def column(name: str, kind: type) -> np.ndarray:
        if kind is bool:
            return np.array([r[name] == "True" for r in rows])
        return np.array([kind(r[name]) for r in rows])

    return TrialLog(rows[0]["algorithm"], rows[0]["setting"], int(rows[0]["seed"]),
                    column("assembly_time", float), column("deterministic_time", float),
                    column("unwanted", bool), column("finished", bool),
                    column("invalid_actions", int))


def read_trial(path: Path) -> TrialLog:
    """Read one trial CSV written by :func:`run_trial` (whether recorded or not)."""
    return _trial_log(path, read_rows(path))


def recorded_trials(folder: Path) -> tuple[list[TrialLog], list[str]]:
    """Every recorded trial log in ``folder/trials`` (sorted by file name), and the names of
    the CSV files that are not one (no record beside it, another file than recorded,
    unreadable), which are left out.

    A record written before logs were checksummed vouches for a log of its length.
    """
    return recorded_logs(folder, _trial_log, kind="trial", unchecked_length="episodes")


def read_trials(folder: Path) -> list[TrialLog]:
    """:func:`recorded_trials`' logs; one warning names the files left out, if any."""
    logs, ignored = recorded_trials(folder)
    if ignored:
        warnings.warn(f"{terminal_safe(str(folder / 'trials'))}: {ignored_note(ignored)}",
                      stacklevel=2)
    return logs
