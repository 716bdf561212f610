"""One trial of the paper's study: one learner trained once in one setting with one seed.

A :class:`Trial` is a :class:`~hrc_asp.experiments.runner.Trial`: the runner writes its episode
log and record, skips it when complete, and :func:`read_trial` / :func:`recorded_trials` read
the logs back. The scaling and tuning studies train through the same trial.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from hrc_asp.errors import StudyError
from hrc_asp.experiments.paper.metrics import TrialLog
from hrc_asp.experiments.runner import (
    TrialOutput,
    read_rows,
    recorded_logs,
    signature_of,
    warn_ignored,
    write_trial,
)
from hrc_asp.policies.episode_log import LOG_COLUMNS, log_rows
from hrc_asp.policies.registry import get_learner
from hrc_asp.policies.telemetry import Telemetry, run_folder
from hrc_asp.policies.training import check_setting
from hrc_asp.problem.io import load_problem, problem_to_dict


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


def run_trial(trial: Trial, out: Path, progress: Any = None) -> dict[str, Any]:
    """Train one trial and write its log and completion record; return the record."""
    return write_trial(out, trial, trial.produce(out, progress))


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
    warn_ignored(folder, ignored)
    return logs
