"""The scaling study: the paper's study run over product-like problems of growing size.

For each size the study generates one product-like problem
(:func:`~hrc_asp.problem.product.generate_product` with the study's problem seed), computes its
reference once (:func:`~hrc_asp.solver.solve_reference`: the exact DP where its memory estimate
fits, else CP-SAT within a time limit, which may only bound the best wanted time), and runs
the learners x seeds trials of :mod:`hrc_asp.experiments.study` on it, in the deterministic
setting (the reference is the deterministic problem's). A run folder holds::

    scaling.json                 the configuration, the generator's arguments, the problems
    tasks-08/problem.toml        the generated problem (one folder per size)
    tasks-08/reference.json      its reference and the solver settings that gave it
    tasks-08/study.json          the paper study's configuration of that size, with the
                                 per-learner episode caps and hyperparameters over it
    tasks-08/trials/*.csv|json   the trial logs and records of the study runner

Everything resumes: a problem file is rewritten only when the generator gives another text, a
reference is reused when its problem file is the same (and it is optimal, or was computed with
the same solver settings), and the runner skips every trial whose record matches. Since a
trial's numbers depend only on its problem and its seed, the same command gives byte-identical
trial logs; the references may not be (CP-SAT stopped by its time limit on several threads
depends on timing), which changes the report's reference, never a trial.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from hrc_asp.checks import check_integer, is_number
from hrc_asp.errors import ConfigurationError, StudyError
from hrc_asp.experiments.runner import Backend, run_trials, write_json
from hrc_asp.experiments.study import StudyConfig, Trial, run_trial
from hrc_asp.output import terminal_safe, write_atomically
from hrc_asp.policies.registry import get_learner, learner_entry
from hrc_asp.problem.generator import check_seed
from hrc_asp.problem.io import load_problem, problem_to_toml
from hrc_asp.problem.product import generate_product
from hrc_asp.solver import ReferenceSolution, solve, solve_reference
from hrc_asp.solver.limits import DEFAULT_MEMORY_LIMIT, MAX_SOLVER_TASKS, estimate_dp
from hrc_asp.solver.sampling import sample_stats

#: The learners of the scaling study (the paper's three deep and tabular learners beside
#: PPO, masked Rainbow, the model-based learner and the greedy floor).
LEARNERS = ("qlearning", "dqn", "a2c", "ppo", "rainbow-masked", "model-based", "greedy")
#: Problem sizes (tasks) of the scaling study.
SIZES = (8, 12, 16, 24, 32, 48)
#: Smallest problem of a scaling study (one task leaves nothing to learn).
MIN_SIZE = 2
#: Largest: the reference's solvers take up to this many tasks.
MAX_SIZE = MAX_SOLVER_TASKS
#: CP-SAT's time limit for a reference, in seconds (computed once per problem).
DEFAULT_TIME_LIMIT = 300.0
#: Learners whose trials stop earlier than the study's episodes (at most this many): the
#: model-based learner is on its plateau within a few hundred episodes (docs/sample-efficiency)
#: while its planning grows with the problem (about 0.3 s an episode at 48 tasks), so 10 000
#: of its episodes would cost more than every other trial of the study together.
MAX_EPISODES: dict[str, int] = {"model-based": 1000}
#: Hyperparameters over a learner's defaults in this study: the model-based planner plans
#: exactly up to 2 000 states per layer and keeps a beam of 500 beyond (its defaults, 20 000 and
#: 2 000, cost seconds an episode at 48 tasks; at 8 tasks both plan exactly).
HYPERPARAMETERS: dict[str, dict[str, Any]] = {"model-based": {"max_states": 2_000,
                                                              "beam_width": 500}}
#: The unwanted share of a problem's sequences is counted exactly where the DP fits this...
SHARE_EXACT_MEMORY = 256 * 2**20
#: ...and else estimated from this many random sequences (with seed 0, so always the same).
SHARE_SAMPLES = 2_000
#: The only setting: the reference is the best wanted time of the deterministic problem.
SETTING = "deterministic"
#: The study record in the run folder.
RECORD = "scaling.json"
#: The reference record in each problem's folder.
REFERENCE = "reference.json"


@dataclass(frozen=True)
class ScalingConfig:
    """Which scaling study to run: learners x sizes x seeds x episodes (``max_episodes``:
    fewer for some learners; ``hyperparameters``: per learner, over its defaults), and the
    references' solver settings (CP-SAT's ``time_limit`` in seconds, ``workers`` threads, 0:
    every core; the DP's ``memory_limit`` in bytes)."""

    learners: tuple[str, ...] = LEARNERS
    sizes: tuple[int, ...] = SIZES
    seeds: tuple[int, ...] = tuple(range(5))
    episodes: int = 10_000
    problem_seed: int = 0
    time_limit: float = DEFAULT_TIME_LIMIT
    memory_limit: int = DEFAULT_MEMORY_LIMIT
    workers: int = 0
    max_episodes: dict[str, int] = field(default_factory=lambda: dict(MAX_EPISODES))
    hyperparameters: dict[str, dict[str, Any]] = field(
        default_factory=lambda: {name: dict(given) for name, given in HYPERPARAMETERS.items()})

    def __post_init__(self) -> None:
        if not self.sizes:
            raise ConfigurationError("at least one problem size is needed")
        for size in self.sizes:
            check_integer(size, "problem sizes", MIN_SIZE, MAX_SIZE,
                          what=f"integers from {MIN_SIZE} to {MAX_SIZE} tasks")
        if len(set(self.sizes)) != len(self.sizes):
            raise ConfigurationError(f"problem sizes repeat: {list(self.sizes)}")
        check_seed(self.problem_seed)
        if not (isinstance(self.time_limit, int | float) and 0 < self.time_limit < 1e7):
            raise ConfigurationError(f"time_limit must be a positive number of seconds, got "
                                     f"{self.time_limit!r}")
        check_integer(self.memory_limit, "memory_limit", 1, what="a positive number of bytes")
        check_integer(self.workers, "workers", 0)
        self.study(self.sizes[0], Path("."))  # learners, seeds and episodes, as a study's
        self._check_learner_settings()

    def _check_learner_settings(self) -> None:
        """Per-learner episode caps and hyperparameters name known learners and valid values
        (a learner outside ``learners`` may have them: they are unused then)."""
        if not isinstance(self.max_episodes, dict) or not isinstance(self.hyperparameters, dict):
            raise ConfigurationError("max_episodes and hyperparameters must map learner names "
                                     "to values")
        for name, cap in self.max_episodes.items():
            learner_entry(name)  # an unknown name raises
            check_integer(cap, f"max_episodes[{name!r}]", 100,
                          what="an integer of at least 100 (the report averages the last 100)")
        for name, given in self.hyperparameters.items():
            learner_entry(name)  # an unknown name raises
            if not isinstance(given, dict):
                raise ConfigurationError(f"hyperparameters[{name!r}] must be a table of "
                                         f"values, got {given!r}")
            # Unknown keys and values of the wrong type raise here, before any trial.
            get_learner(name).merged_hyperparameters(given)

    def study(self, size: int, out: Path) -> StudyConfig:
        """The paper study's configuration of one problem of this study (its file in ``out``)."""
        return StudyConfig(algorithms=self.learners, settings=(SETTING,), seeds=self.seeds,
                           episodes=self.episodes, problem=str(problem_path(out, size)))

    def trials(self, size: int, out: Path) -> list[Trial]:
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


def size_folder(out: Path, size: int) -> Path:
    """The folder of one problem size in the run folder ``out``."""
    return out / f"tasks-{size:02d}"


def problem_path(out: Path, size: int) -> Path:
    """The generated problem file of one size."""
    return size_folder(out, size) / "problem.toml"


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def write_problem(config: ScalingConfig, out: Path, size: int) -> Path:
    """Generate the problem of one size into its folder (kept when the file already holds the
    same text, so its date tells when it was first made); return its path."""
    text = problem_to_toml(generate_product(**config.generator_arguments(size)))
    path = problem_path(out, size)
    try:
        same = path.read_text(encoding="utf-8") == text
    except (OSError, UnicodeDecodeError):
        same = False
    if not same:
        write_atomically(path, text)
    return path


def _reference_dict(solution: ReferenceSolution, wall: float) -> dict[str, Any]:
    return {**solution.solve_dict(), "problem": solution.problem, "tasks": solution.tasks,
            "wall_time_s": wall}


def read_reference(out: Path, size: int) -> dict[str, Any] | None:
    """The recorded reference of one size (its record's ``reference``), or None without one."""
    try:
        record = json.loads((size_folder(out, size) / REFERENCE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or not isinstance(record.get("reference"), dict):
        return None
    return record


def reference_matches(record: dict[str, Any] | None, problem_sha256: str,
                      settings: dict[str, Any]) -> bool:
    """Whether a reference record may be reused: made on the same problem file, and optimal
    (no setting makes it better) or made with the same solver settings."""
    if record is None or record.get("problem_sha256") != problem_sha256:
        return False
    reference = record["reference"]
    return reference.get("optimal") is True or record.get("solver") == settings


def compute_reference(config: ScalingConfig, out: Path, size: int) -> tuple[dict[str, Any], bool]:
    """The reference of one size's problem: the recorded one if it matches, else solved and
    written atomically; return it and whether it was solved now.

    Raises :class:`~hrc_asp.errors.StudyError` for a reference that measures nothing: every
    sequence unwanted, or CP-SAT found neither a sequence nor a positive bound in time.
    """
    path = problem_path(out, size)
    digest = _sha256(path.read_bytes())
    settings = config.solver_settings()
    record = read_reference(out, size)
    solved = not reference_matches(record, digest, settings)
    if solved:
        start = time.perf_counter()
        solution = solve_reference(str(path), time_limit=config.time_limit,
                                   memory_limit=config.memory_limit,
                                   num_workers=config.workers)
        record = {"problem_sha256": digest, "solver": settings,
                  "reference": _reference_dict(solution, time.perf_counter() - start)}
        write_json(size_folder(out, size) / REFERENCE, record)
    assert record is not None
    reference = record["reference"]
    if reference_value(reference) is None:
        raise StudyError(f"{terminal_safe(path)}: no reference to measure against (status "
                         f"{reference.get('status')!r}: "
                         + ("every sequence is unwanted)" if reference.get("status") ==
                            "infeasible" else "CP-SAT found no sequence and no positive bound "
                            "within the time limit; raise the time limit)"))
    return reference, solved


def reference_value(reference: dict[str, Any]) -> float | None:
    """What gaps are measured against: the best wanted time when the reference is optimal,
    else the proven lower bound on it (None when there is no positive one)."""
    value = reference.get("time") if reference.get("optimal") else reference.get("lower_bound")
    if not is_number(value) or not value > 0:
        return None
    return float(value)


def unwanted_share(path: Path) -> dict[str, Any]:
    """What share of a problem's feasible sequences are unwanted: exact (the DP's counts) where
    the DP fits :data:`SHARE_EXACT_MEMORY`, else Knuth's estimate from :data:`SHARE_SAMPLES`
    random sequences. A learner that explores at random meets wanted sequences this rarely."""
    problem = load_problem(path)
    if estimate_dp(problem, SHARE_EXACT_MEMORY).fits:
        counts = solve(problem, max_sequences=1)
        return {"fraction": 1.0 - counts.wanted_sequences / counts.sequences, "exact": True}
    return {"fraction": sample_stats(problem, SHARE_SAMPLES, seed=0).unwanted_fraction,
            "exact": False, "samples": SHARE_SAMPLES}


def _record(config: ScalingConfig, out: Path, references: dict[int, dict[str, Any]],
            facts: dict[str, Any] | None = None) -> dict[str, Any]:
    problems = []
    for size in config.sizes:
        path = problem_path(out, size)
        problems.append({
            "tasks": size, "folder": size_folder(out, size).name,
            "file": str(path.relative_to(out)), "sha256": _sha256(path.read_bytes()),
            "generator": "hrc_asp.problem.product.generate_product",
            "arguments": config.generator_arguments(size),
            "command": config.generate_command(size),
            "reference": references.get(size)})
    return {"config": asdict(config), "setting": SETTING, "problems": problems, **(facts or {})}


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


def run_scaling(config: ScalingConfig, out: Path, jobs: int | None = None,
                on_done: Callable[[Trial, dict[str, Any] | None], None] | None = None,
                on_reference: Callable[[int, dict[str, Any], bool], None] | None = None,
                backend: Backend = "local", address: str | None = None) -> dict[str, Any]:
    """Run every part of ``config`` not already done in ``out``; return its timing facts.

    First every problem is generated and its reference computed (``on_reference(size,
    reference, solved_now)`` after each), so a problem without a usable reference fails before
    any training; then each size's trials run through the study runner over ``jobs`` workers,
    smallest problem first (``on_done`` as for :func:`~hrc_asp.experiments.study.run_study`;
    ``backend`` and ``address`` as for :func:`~hrc_asp.experiments.runner.run_trials`).
    """
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    references: dict[int, dict[str, Any]] = {}
    solved = 0
    for size in sorted(config.sizes):
        write_problem(config, out, size)
        references[size], now = compute_reference(config, out, size)
        solved += now
        if on_reference is not None:
            on_reference(size, references[size], now)
    write_json(out / RECORD, _record(config, out, references))
    ran = total = 0
    used_jobs = 1
    for size in sorted(config.sizes):
        folder = size_folder(out, size)
        study = config.study(size, out)
        trials = config.trials(size, out)
        facts = run_trials(trials, folder, jobs, on_done, run=run_trial, backend=backend,
                           address=address)
        write_json(folder / "study.json", {
            "config": asdict(study), "max_episodes": config.max_episodes,
            "hyperparameters": config.hyperparameters, "trials": len(trials), "ran": facts.ran,
            "jobs": facts.jobs, "wall_time_s": facts.wall_time_s})
        ran, total, used_jobs = ran + facts.ran, total + len(trials), max(used_jobs, facts.jobs)
    facts_all = {"trials": total, "ran": ran, "references_solved": solved, "jobs": used_jobs,
                 "wall_time_s": time.perf_counter() - start}
    write_json(out / RECORD, _record(config, out, references, facts_all))
    return facts_all
