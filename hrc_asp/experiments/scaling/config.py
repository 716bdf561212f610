"""What a scaling study runs: learners x problems (generated sizes and benchmark suite
entries) x seeds x episodes, and the solver settings of the references; where each problem's
files lie in the run folder; the record's configuration read back."""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from hrc_asp.checks import check_integer, check_seconds
from hrc_asp.errors import ConfigurationError, StudyError
from hrc_asp.experiments.config import StudyConfigBase
from hrc_asp.experiments.paper.config import StudyConfig, check_trial_episodes
from hrc_asp.experiments.paper.trial import Trial
from hrc_asp.output import terminal_safe
from hrc_asp.policies.registry import get_learner, learner_entry
from hrc_asp.problem.generator import check_seed
from hrc_asp.problem.suite import lookup
from hrc_asp.problem.validation import MAX_TASKS
from hrc_asp.solver.limits import DEFAULT_MEMORY_LIMIT

#: The learners of the scaling study (the paper's three deep and tabular learners beside
#: PPO, masked Rainbow, the model-based learner in both time signals, its default and the
#: paper's episode totals, and the greedy floor).
LEARNERS = ("qlearning", "dqn", "a2c", "ppo", "rainbow-masked", "model-based",
            "model-based-episode", "greedy")
#: The model-based learners (they share the study's caps and planner settings).
MODEL_BASED = ("model-based", "model-based-episode")
#: Problem sizes (tasks) of the scaling study.
SIZES = (8, 12, 16, 24, 32, 48)
#: Smallest problem of a scaling study (one task leaves nothing to learn).
MIN_SIZE = 2
#: Largest: what the validator accepts (the references beyond the DP come from the bounded
#: search, with a proven bound).
MAX_SIZE = MAX_TASKS
#: CP-SAT's time limit for a reference, in seconds (computed once per problem).
DEFAULT_TIME_LIMIT = 300.0
#: The benchmark suite entries of ``hrc-asp scale --suite real``: six SALBP graphs of 7 to 30
#: tasks (order strengths 22 to 83 %) and Mishra & Deb's two products (tools and directions),
#: smallest first. The exact DP gives each reference in seconds, and the study is about the
#: size of the default one over generated problems, so it fits a 2-core machine.
REAL_SUITE = ("salbp/mertens", "salbp/jaeschke", "salbp/jackson", "mishra-deb/motor-drive",
              "mishra-deb/punching-machine", "salbp/mitchell", "salbp/heskia",
              "salbp/sawyer30")
#: The benchmark suite entries of ``hrc-asp scale --suite products``: the SALBP products of
#: 25 to 111 tasks with derived tools, corrections and preferences, smallest first. Their
#: references beyond 60 tasks are the bounded search's (a proven bound where it is not
#: optimal); ``--references`` reads the suite's precomputed table instead of solving them.
PRODUCTS_SUITE = ("salbp/roszieg", "salbp/heskia", "salbp/buxey", "salbp/sawyer30",
                  "salbp/lutz1", "salbp/gunther", "salbp/kilbrid", "salbp/hahn",
                  "salbp/warnecke", "salbp/tonge70", "salbp/wee-mag", "salbp/arc83",
                  "salbp/lutz2", "salbp/lutz3", "salbp/mukherje", "salbp/arc111")
#: The named suites of ``hrc-asp scale --suite``.
SUITES: dict[str, tuple[str, ...]] = {"real": REAL_SUITE, "products": PRODUCTS_SUITE}
#: What a named suite runs unless the command line says otherwise: ``products`` compares the
#: model-based learners (both signals) with A2C and PPO at the same episodes (the caps), on
#: a budget a cell could spend; the greedy floor beside them.
SUITE_DEFAULTS: dict[str, dict[str, Any]] = {
    "products": {"learners": ("a2c", "ppo", *MODEL_BASED, "greedy"), "episodes": 1000}}
#: Learners whose trials stop earlier than the study's episodes (at most this many): the
#: model-based learner is on its plateau within a few hundred episodes (docs/sample-efficiency)
#: while its planning grows with the problem (about 0.3 s an episode at 48 tasks), so 10 000
#: of its episodes would cost more than every other trial of the study together.
MAX_EPISODES: dict[str, int] = {name: 1000 for name in MODEL_BASED}
#: Hyperparameters over a learner's defaults in this study: none. The model-based planner's
#: defaults scale (the exact DP while it fits, the local search beyond, a fraction of a second
#: an episode at 111 tasks), and both time signals plan alike, so that they differ in what
#: they learn from only.
HYPERPARAMETERS: dict[str, dict[str, Any]] = {}
#: The only setting: the reference is the best wanted time of the deterministic problem.
SETTING = "deterministic"
#: The study record in the run folder.
RECORD = "scaling.json"


@dataclass(frozen=True, kw_only=True)
class ScalingConfig(StudyConfigBase):
    """Which scaling study to run: learners x problems x seeds x episodes (``max_episodes``:
    fewer for some learners; ``hyperparameters``: per learner, over its defaults), and the
    references' solver settings (CP-SAT's ``time_limit`` in seconds, ``workers`` threads, 0:
    every core; the DP's ``memory_limit`` in bytes). The problems are the product-like ones of
    ``sizes`` (tasks) and the benchmark suite's ``entries`` (names, read from the data folder
    of :mod:`hrc_asp.problem.suite`)."""

    learners: tuple[str, ...] = LEARNERS
    sizes: tuple[int, ...] = SIZES
    entries: tuple[str, ...] = ()
    problem_seed: int = 0
    time_limit: float = DEFAULT_TIME_LIMIT
    memory_limit: int = DEFAULT_MEMORY_LIMIT
    workers: int = 0
    #: A folder of precomputed suite references (``<entry>.json`` as the suite's reference
    #: table writes them, e.g. ``docs/benchmarks/results``), read before solving; "": none.
    reference_table: str = ""
    max_episodes: dict[str, int] = field(default_factory=lambda: dict(MAX_EPISODES))
    hyperparameters: dict[str, dict[str, Any]] = field(
        default_factory=lambda: {name: dict(given) for name, given in HYPERPARAMETERS.items()})

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.sizes and not self.entries:
            raise ConfigurationError("at least one problem size or suite entry is needed")
        for size in self.sizes:
            check_integer(size, "problem sizes", MIN_SIZE, MAX_SIZE,
                          what=f"integers from {MIN_SIZE} to {MAX_SIZE} tasks")
        if len(set(self.sizes)) != len(self.sizes):
            raise ConfigurationError(f"problem sizes repeat: {list(self.sizes)}")
        for name in self.entries:
            entry = lookup(name) if isinstance(name, str) else None  # unknown names raise
            if entry is None or entry.name != name:
                raise ConfigurationError(f"suite entries must be spelled as 'hrc-asp problems' "
                                         f"lists them, got {name!r}")
            if not MIN_SIZE <= entry.tasks <= MAX_SIZE:
                raise ConfigurationError(f"suite entry {name}: {entry.tasks} tasks; a scaling "
                                         f"study takes {MIN_SIZE} to {MAX_SIZE}")
        if len(set(self.entries)) != len(self.entries):
            raise ConfigurationError(f"suite entries repeat: {list(self.entries)}")
        check_seed(self.problem_seed)
        check_seconds(self.time_limit, "time_limit")
        check_integer(self.memory_limit, "memory_limit", 1, what="a positive number of bytes")
        check_integer(self.workers, "workers", 0)
        if not isinstance(self.reference_table, str):
            raise ConfigurationError(f"reference_table must be a folder name, got "
                                     f"{self.reference_table!r}")
        self.study(self.problems()[0], Path("."))  # the learners and episodes, as a study's
        self._check_learner_settings()

    def _check_learner_settings(self) -> None:
        """Per-learner episode caps and hyperparameters name known learners and valid values
        (a learner outside ``learners`` may have them: they are unused then)."""
        if not isinstance(self.max_episodes, dict) or not isinstance(self.hyperparameters, dict):
            raise ConfigurationError("max_episodes and hyperparameters must map learner names "
                                     "to values")
        for name, cap in self.max_episodes.items():
            learner_entry(name)  # an unknown name raises
            check_trial_episodes(cap, f"max_episodes[{name!r}]")
        for name, given in self.hyperparameters.items():
            learner_entry(name)  # an unknown name raises
            if not isinstance(given, dict):
                raise ConfigurationError(f"hyperparameters[{name!r}] must be a table of "
                                         f"values, got {given!r}")
            # Unknown keys and values of the wrong type raise here, before any trial.
            get_learner(name).merged_hyperparameters(given)

    def problems(self) -> tuple[int | str, ...]:
        """The study's problems, in the order they run: the sizes, smallest first, then the
        suite entries as given."""
        return (*sorted(self.sizes), *self.entries)

    def study(self, size: int | str, out: Path) -> StudyConfig:
        """The paper study's configuration of one problem of this study (its file in ``out``)."""
        return StudyConfig(algorithms=self.learners, settings=(SETTING,), seeds=self.seeds,
                           episodes=self.episodes, problem=str(problem_path(out, size)))

    def trials(self, size: int | str, out: Path) -> list[Trial]:
        """The trials of one problem size: the study's, in its cost order, with this study's
        episode caps and hyperparameters (both in each trial's signature)."""
        return [replace(trial, episodes=self.episodes_of(trial.algorithm),
                        hyperparameters={**trial.hyperparameters,
                                         **self.hyperparameters.get(trial.algorithm, {})})
                for trial in self.study(size, out).trials()]

    def episodes_of(self, learner: str) -> int:
        """The episodes of one learner's trials."""
        return min(self.episodes, self.max_episodes.get(learner, self.episodes))

    def episodes_text(self, unit: str = "") -> str:
        """``"10000 episodes"`` + ``unit``, then the learners that run fewer, e.g.
        ``" (model-based 1000)"``."""
        fewer = [f"{name} {self.episodes_of(name)}" for name in self.learners
                 if self.episodes_of(name) < self.episodes]
        return f"{self.episodes} episodes{unit}" + (f" ({', '.join(fewer)})" if fewer else "")

    def solver_settings(self) -> dict[str, Any]:
        """What decides a reference besides the problem (recorded beside it)."""
        return {"time_limit": float(self.time_limit), "memory_limit": self.memory_limit,
                "workers": self.workers, "seed": 0}

    def generator_arguments(self, size: int) -> dict[str, Any]:
        """The arguments of :func:`~hrc_asp.problem.product.generate_product` for one size
        (the others keep its defaults)."""
        return {"n_tasks": size, "seed": self.problem_seed}

    def generate_command(self, size: int) -> str:
        """The ``hrc-asp generate`` command that prints the same problem."""
        return f"hrc-asp generate --structure product --tasks {size} --seed {self.problem_seed}"


def size_folder(out: Path, size: int | str) -> Path:
    """The folder of one problem in the run folder ``out``: ``tasks-08`` for a size,
    ``suite/salbp/tonge70`` for a suite entry."""
    if isinstance(size, str):
        return out / "suite" / size
    return out / f"tasks-{size:02d}"


def problem_path(out: Path, size: int | str) -> Path:
    """The problem file of one size or suite entry (the study's trials read it)."""
    return size_folder(out, size) / "problem.toml"


def read_scaling_record(out: Path) -> dict[str, Any]:
    """The run folder's ``scaling.json``; raises :class:`~hrc_asp.errors.StudyError` when it
    is missing or is not a scaling study's record."""
    path = out / RECORD
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise StudyError(f"{terminal_safe(path)}: not a scaling study's record "
                         f"({type(exc).__name__})") from None
    if not isinstance(record, dict) or not isinstance(record.get("config"), dict):
        raise StudyError(f"{terminal_safe(path)}: not a scaling study's record (expected an "
                         "object with a 'config' object)")
    return record


def config_from_record(record: dict[str, Any]) -> ScalingConfig:
    """The :class:`ScalingConfig` a ``scaling.json`` holds (lists back to tuples)."""
    # Records from before the per-learner settings ran every learner uncapped, as studied.
    data = {"max_episodes": {}, "hyperparameters": {}, **record["config"]}
    try:
        return ScalingConfig(**{key: tuple(value) if isinstance(value, list) else value
                                for key, value in data.items()})
    except TypeError as exc:
        raise StudyError(f"{RECORD}: not a scaling study's configuration ({exc})") from None


