"""Cross-play: robots trained beside one human model, evaluated beside every other.

A robot that learned to work beside one simulated human may fail beside another (the
human-AI coordination question of Overcooked-AI). For each seed and each training human, a
robot is trained on ``RobotAssist-v0`` beside that human (MaskablePPO, as in
:mod:`hrc_asp.experiments.hrc_study`) and then evaluated beside every human of the study: the
training humans and held-out humans that no robot trained beside. The greedy robot (critical
path first, :class:`~hrc_asp.policies.team.baselines.GreedyRobotPolicy`) is evaluated beside
every human too, as the untrained reference. Every robot sees the same evaluation episodes
(episode seed ``10000 * seed + episode``), so the cells of one column differ only by the
robot.

Each (seed, training human) pair, and the greedy robot of each seed, is one trial of
:mod:`hrc_asp.experiments.runner`: an interrupted study resumes, the work spreads over worker
processes, and a trial whose signature changed is rerun. :func:`write_cross_play_report`
writes ``matrix.csv`` (one row per robot and evaluation human) and ``report.md`` (matrices of
makespan, unwanted rate and peak fatigue, and the own-partner vs other-partner summary).

A human is given as a :class:`HumanSpec`, written ``MODEL`` or ``MODEL:KEY=VALUE,KEY=VALUE``
(values read as numbers or true/false when they look like one; commas inside parentheses
belong to the value, so ``randomized:fatigue_rate=uniform(0.01, 0.04)`` is one option).
"""

from __future__ import annotations

import csv
import io
import json
import re
import shlex
import time
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from hrc_asp.errors import ConfigurationError, StudyError
from hrc_asp.experiments import runner
from hrc_asp.experiments.runner import TrialOutput, signature_of
from hrc_asp.humans import human_model_names, make_human
from hrc_asp.humans.registry import option_value
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.output import markdown_text, terminal_safe, write_atomically
from hrc_asp.problem.io import load_problem, problem_to_dict
from hrc_asp.seeding import check_seeds, seeds_text

#: The robot row of the untrained reference.
GREEDY = "greedy robot"
COLUMNS = ("robot", "evaluated_with", "seed", "episode", "makespan", "unwanted",
           "peak_fatigue", "conflicts", "rests", "invalid_actions")
MATRIX_COLUMNS = ("trained_with", "evaluated_with", "heldout", "seeds", "makespan",
                  "makespan_std", "unwanted", "unwanted_std", "peak_fatigue",
                  "peak_fatigue_std", "conflicts", "conflicts_std", "rests", "rests_std",
                  "invalid_actions")
_METRICS = ("makespan", "unwanted", "peak_fatigue", "conflicts", "rests")
#: Part of every trial's signature: bump when a change alters a trial's numbers (training,
#: the team environment, the human models, the evaluation), so that older trials are rerun.
VERSION = 1

_SPEC = re.compile(r"^(?P<model>[^=]*?)(?::(?P<options>[A-Za-z_][A-Za-z0-9_]*\s*=.*))?$",
                   re.DOTALL)
_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _value_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _split_options(text: str) -> list[str]:
    """``text`` split at the commas outside parentheses."""
    parts, depth, start = [], 0, 0
    for i, char in enumerate(text):
        if char == "(":
            depth += 1
        elif char == ")":
            depth -= 1
        elif char == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return parts


@dataclass(frozen=True)
class HumanSpec:
    """A simulated human of the study: a model name (registered, or ``module:Class``) and its
    options, in key order."""

    model: str
    options: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "options", tuple(sorted(dict(self.options).items())))

    @classmethod
    def of(cls, model: str, **options: Any) -> HumanSpec:
        """The spec of ``model`` with ``options``."""
        return cls(model, tuple(options.items()))

    @classmethod
    def parse(cls, text: str) -> HumanSpec:
        """``MODEL`` or ``MODEL:KEY=VALUE,KEY=VALUE``; a ConfigurationError naming ``text``."""
        found = _SPEC.match(text.strip())
        model = found.group("model").strip() if found else ""
        if not model:
            raise ConfigurationError(f"human spec {text!r}: expected MODEL or "
                                     "MODEL:KEY=VALUE,KEY=VALUE")
        options: dict[str, Any] = {}
        given = found.group("options")
        for item in _split_options(given) if given else []:
            key, sep, value = item.partition("=")
            key = key.strip()
            if not sep or not _KEY.match(key):
                raise ConfigurationError(f"human spec {text!r}: {item.strip()!r} is not "
                                         "KEY=VALUE")
            if key in options:
                raise ConfigurationError(f"human spec {text!r}: option {key!r} given twice")
            options[key] = option_value(value)
        return cls(model, tuple(options.items()))

    @classmethod
    def coerce(cls, spec: HumanSpec | str) -> HumanSpec:
        """``spec`` itself, or the spec its text gives."""
        if isinstance(spec, HumanSpec):
            return spec
        if isinstance(spec, str):
            return cls.parse(spec)
        raise ConfigurationError(f"a human spec is a HumanSpec or text, got {spec!r}")

    @property
    def label(self) -> str:
        """The spec as text (what :meth:`parse` reads back)."""
        if not self.options:
            return self.model
        return f"{self.model}:" + ",".join(f"{k}={_value_text(v)}" for k, v in self.options)

    @property
    def kwargs(self) -> dict[str, Any]:
        """The options as the model's keyword arguments."""
        return dict(self.options)

    def check(self, problem: Any) -> None:
        """Build the model once for ``problem``: a ConfigurationError naming the spec if it
        cannot be built (unknown model or option, a value out of range)."""
        try:
            make_human(self.model, problem, **self.kwargs)
        except ConfigurationError as exc:
            raise ConfigurationError(f"human spec {self.label!r}: {exc}") from None

    def as_dict(self) -> dict[str, Any]:
        """The spec as JSON: ``{"model", "options", "label"}``."""
        return {"model": self.model, "options": self.kwargs, "label": self.label}


#: The population: a fatigued human whose rates are drawn for every assembly over the range
#: of the fatigue presets (:mod:`hrc_asp.humans.presets`).
POPULATION = HumanSpec.of("randomized", inner="fatigued", fatigue_rate="uniform(0.01, 0.04)",
                          recovery_rate="uniform(0.025, 0.10)")
DEFAULT_TRAIN_HUMANS: tuple[HumanSpec, ...] = (
    HumanSpec("fatigued"), HumanSpec("fatigued-fast"), HumanSpec("fatigued-slow-recovery"),
    HumanSpec("boltzmann-fatigued"), POPULATION)


def default_heldout_humans() -> tuple[HumanSpec, ...]:
    """The default held-out humans: the other two fatigue presets, ``adaptive`` when that model
    is registered, and a noisier Boltzmann-rational fatigued human (``beta`` 0.3)."""
    adaptive = (HumanSpec("adaptive"),) if "adaptive" in human_model_names() else ()
    return (HumanSpec("fatigued-slow"), HumanSpec("fatigued-fast-recovery"), *adaptive,
            HumanSpec.of("boltzmann-fatigued", beta=0.3))


@dataclass(frozen=True)
class CrossPlayConfig:
    """What to run: problem, the humans robots train beside, the held-out humans, seeds,
    budgets and the team's rules."""

    problem: str = "airplane"
    train_humans: tuple[HumanSpec, ...] = DEFAULT_TRAIN_HUMANS
    heldout_humans: tuple[HumanSpec, ...] = field(default_factory=default_heldout_humans)
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    robot_steps: int = 50_000
    episodes: int = 20
    rules: TeamRules = field(default_factory=TeamRules)

    def __post_init__(self) -> None:
        if not self.seeds:
            raise ConfigurationError("at least one seed is needed")
        check_seeds(self.seeds)
        for name in ("robot_steps", "episodes"):
            if getattr(self, name) < 1:
                raise ConfigurationError(f"{name} must be at least 1, got {getattr(self, name)}")
        if not isinstance(self.rules, TeamRules):
            raise ConfigurationError(f"rules must be a TeamRules, got {self.rules!r}")
        train = tuple(HumanSpec.coerce(s) for s in self.train_humans)
        heldout = tuple(HumanSpec.coerce(s) for s in self.heldout_humans)
        object.__setattr__(self, "train_humans", train)
        object.__setattr__(self, "heldout_humans", heldout)
        if not train:
            raise ConfigurationError("cross-play needs at least one training human")
        seen: set[str] = set()
        for spec in (*train, *heldout):
            if spec.label in seen:
                raise ConfigurationError(f"human spec {spec.label!r} is named twice (a held-out "
                                         "human must not be a training human)")
            seen.add(spec.label)
        problem = load_problem(self.problem)
        for spec in (*train, *heldout):
            spec.check(problem)

    @property
    def evaluated(self) -> tuple[HumanSpec, ...]:
        """Every human the robots are evaluated beside: training humans, then held-out ones."""
        return (*self.train_humans, *self.heldout_humans)

    def trials(self) -> list[CrossPlayTrial]:
        """Per seed: the greedy robot's trial, then one per training human."""
        return [CrossPlayTrial(self, seed, spec)
                for seed in self.seeds for spec in (None, *self.train_humans)]

    def as_dict(self) -> dict[str, Any]:
        """The configuration as JSON (what :meth:`from_dict` reads back)."""
        return {"problem": self.problem,
                "train_humans": [s.as_dict() for s in self.train_humans],
                "heldout_humans": [s.as_dict() for s in self.heldout_humans],
                "seeds": list(self.seeds), "robot_steps": self.robot_steps,
                "episodes": self.episodes, **self.rules.as_dict()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CrossPlayConfig:
        """The configuration :meth:`as_dict` wrote."""
        def specs(key: str) -> tuple[HumanSpec, ...]:
            return tuple(HumanSpec(s["model"], tuple(s["options"].items())) for s in data[key])

        return cls(problem=data["problem"], train_humans=specs("train_humans"),
                   heldout_humans=specs("heldout_humans"), seeds=tuple(data["seeds"]),
                   robot_steps=data["robot_steps"], episodes=data["episodes"],
                   rules=TeamRules.from_dict(data))

    def command(self) -> str:
        """The ``hrc-asp`` command line that runs this study."""
        parts = ["hrc-asp", "hrc-study", "--cross-play", "--problem", self.problem,
                 "--seeds", seeds_text(self.seeds),
                 "--robot-steps", str(self.robot_steps), "--episodes", str(self.episodes)]
        for option, specs in (("--train-human", self.train_humans),
                              ("--heldout-human", self.heldout_humans)):
            for spec in specs:
                parts += [option, spec.label]
        return shlex.join(parts + self.rules.command_arguments())


def _slug(label: str) -> str:
    """A file name for a spec: its text's letters and digits, and a hash of the whole."""
    stem = re.sub(r"[^A-Za-z0-9]+", "-", label).strip("-")[:40].rstrip("-")
    return f"{stem}-{signature_of({'label': label})[:6]}"


@dataclass(frozen=True)
class CrossPlayTrial:
    """One robot of one seed (a :class:`~hrc_asp.experiments.runner.Trial`): trained beside
    ``trained_with`` (None: the greedy robot, not trained), then evaluated beside every human
    of the study."""

    columns: ClassVar[tuple[str, ...]] = COLUMNS

    config: CrossPlayConfig
    seed: int
    trained_with: HumanSpec | None

    @property
    def robot(self) -> str:
        """The robot's row in the matrix: its training human's label, or :data:`GREEDY`."""
        return GREEDY if self.trained_with is None else self.trained_with.label

    @property
    def name(self) -> str:
        who = "greedy" if self.trained_with is None else _slug(self.trained_with.label)
        return f"seed{self.seed:02d}-{who}"

    @property
    def expected_rows(self) -> int:
        """One row per evaluation human and episode."""
        return len(self.config.evaluated) * self.config.episodes

    def signature(self) -> str:
        """Hash of everything that decides this trial's numbers."""
        config = self.config
        facts: dict[str, Any] = {
            "version": VERSION, "seed": self.seed, "robot": self.robot,
            "problem": problem_to_dict(load_problem(config.problem)),
            "evaluated_with": [s.as_dict() for s in config.evaluated],
            "episodes": config.episodes, "rules": config.rules.as_dict()}
        if self.trained_with is not None:
            from hrc_asp.policies.team.ppo import RobotPPO

            facts |= {"trained_with": self.trained_with.as_dict(),
                      "robot_steps": config.robot_steps, "ppo": dict(RobotPPO.defaults)}
        return signature_of(facts)

    def identity(self) -> dict[str, Any]:
        return {"seed": self.seed, "robot": self.robot}

    def produce(self, out: Path) -> TrialOutput:
        """Train the robot (saved under ``out/policies``), evaluate it beside every human."""
        from hrc_asp.envs.hrc_assembly_v0 import parallel_env
        from hrc_asp.policies.base import Policy
        from hrc_asp.policies.team.baselines import GreedyRobotPolicy
        from hrc_asp.policies.team.evaluate import play_team_episode

        config, seed, spec = self.config, self.seed, self.trained_with
        problem = load_problem(config.problem)
        start = time.perf_counter()
        robot: Policy
        if spec is None:
            robot = GreedyRobotPolicy(problem)
        else:
            import torch

            from hrc_asp.policies.team.ppo import RobotPPO

            torch.set_num_threads(1)
            facts = {"human_model": spec.model, "human_options": spec.kwargs}
            learner = RobotPPO(problem, seed, env_kwargs={**facts, "rules": config.rules})
            robot = learner.learn(steps=config.robot_steps).policy
            robot.save(out / "policies" / f"robot-{self.name}",
                       trained_on={"problem": config.problem, **facts, **config.rules.as_dict(),
                                   **(robot.trained_on or {})})
        train_time = time.perf_counter() - start
        rows = []
        for human in config.evaluated:
            env = parallel_env(problem=problem, human_model=human.model,
                               human_options=human.kwargs, rules=config.rules,
                               invalid_action="raise")
            for episode in range(config.episodes):
                summary = play_team_episode(env, robot, None, 10_000 * seed + episode)
                rows.append({"robot": self.robot, "evaluated_with": human.label, "seed": seed,
                             "episode": episode,
                             "makespan": repr(float(summary["makespan"])),
                             "unwanted": int(summary["unwanted"]),
                             "peak_fatigue": repr(float(summary["peak_fatigue"])),
                             "conflicts": int(summary["conflicts"]),
                             "rests": int(summary["rests"]),
                             "invalid_actions": sum(summary.get("invalid_actions",
                                                                {}).values())})
        return TrialOutput(rows, before={"train_time_s": train_time,
                                         "wall_time_s": time.perf_counter() - start})


def run_cross_play(config: CrossPlayConfig, out: Path, jobs: int | None = None,
                   on_done: Callable[[CrossPlayTrial, dict[str, Any] | None], None] | None = None,
                   backend: runner.Backend = "local", address: str | None = None,
                   ) -> dict[str, Any]:
    """Run every trial not yet complete in ``out`` (over ``jobs`` processes); write
    ``cross_play.json`` (the configuration and what this pass did) and return it.

    ``on_done(trial, record)`` is called after each trial (``record`` None: already
    complete); ``backend`` and ``address``: as for
    :func:`~hrc_asp.experiments.runner.run_trials`.
    """
    trials = config.trials()
    ran = runner.run_trials(trials, out, jobs, on_done, backend=backend, address=address)
    facts = {"config": config.as_dict(), "trials": [t.name for t in trials], "ran": ran.ran,
             "jobs": ran.jobs, "wall_time_s": ran.wall_time_s}
    runner.write_json(out / "cross_play.json", facts)
    return facts


def read_config(out: Path) -> CrossPlayConfig:
    """The configuration recorded in ``out/cross_play.json``."""
    path = out / "cross_play.json"
    try:
        return CrossPlayConfig.from_dict(json.loads(path.read_text(encoding="utf-8"))["config"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise StudyError(f"{terminal_safe(path)}: not a cross-play study's record ({exc})"
                         ) from None


def _per_seed(rows: Iterable[dict[str, str]]) -> dict[tuple[str, str], dict[int, np.ndarray]]:
    """Per (robot, evaluation human) and seed: the means of :data:`_METRICS` over episodes."""
    grouped: dict[tuple[str, str], dict[int, list[list[float]]]] = {}
    for row in rows:
        cell = grouped.setdefault((row["robot"], row["evaluated_with"]), {})
        cell.setdefault(int(row["seed"]), []).append([float(row[m]) for m in _METRICS])
    return {key: {seed: np.mean(values, axis=0) for seed, values in seeds.items()}
            for key, seeds in grouped.items()}


def cross_play_matrix(config: CrossPlayConfig, rows: list[dict[str, str]],
                      ) -> list[dict[str, Any]]:
    """One entry per robot (the greedy one first) and evaluation human: mean ± std over seeds
    of the per-seed means (the rows of ``matrix.csv``); cells with no rows are left out."""
    per_seed = _per_seed(rows)
    invalid: dict[tuple[str, str], int] = {}
    for row in rows:
        key = (row["robot"], row["evaluated_with"])
        invalid[key] = invalid.get(key, 0) + int(row["invalid_actions"])
    heldout = {s.label for s in config.heldout_humans}
    table = []
    for robot in (GREEDY, *(s.label for s in config.train_humans)):
        for human in (s.label for s in config.evaluated):
            seeds = per_seed.get((robot, human))
            if not seeds:
                continue
            means = np.array(list(seeds.values()))
            entry: dict[str, Any] = {"trained_with": robot, "evaluated_with": human,
                                     "heldout": human in heldout, "seeds": len(seeds)}
            for i, metric in enumerate(_METRICS):
                entry[metric] = float(means[:, i].mean())
                entry[f"{metric}_std"] = float(means[:, i].std())
            entry["invalid_actions"] = invalid[(robot, human)]
            table.append(entry)
    return table


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def _shown(value: float | None, digits: int = 2, sign: bool = False) -> str:
    if value is None:
        return "n/a"
    return f"{value:+.{digits}f}" if sign else f"{value:.{digits}f}"


def own_partner_summary(config: CrossPlayConfig, table: list[dict[str, Any]],
                        ) -> list[dict[str, Any]]:
    """Per trained robot: mean makespan beside its own training human, beside the other
    training humans and beside the held-out humans, each also as the difference to the greedy
    robot beside the same humans (which removes how fast the humans themselves are)."""
    cell = {(r["trained_with"], r["evaluated_with"]): r["makespan"] for r in table}
    train = [s.label for s in config.train_humans]
    heldout = [s.label for s in config.heldout_humans]
    summary = []
    for robot in train:
        groups = {"own": [robot], "other": [h for h in train if h != robot], "heldout": heldout}
        entry: dict[str, Any] = {"robot": robot}
        for group, humans in groups.items():
            pairs = [(cell[(robot, h)], cell.get((GREEDY, h))) for h in humans
                     if (robot, h) in cell]
            entry[group] = _mean([m for m, _ in pairs])
            entry[f"{group}_vs_greedy"] = _mean([m - g for m, g in pairs if g is not None])
        summary.append(entry)
    return summary


def _matrix_lines(config: CrossPlayConfig, table: list[dict[str, Any]], metric: str,
                  ids: dict[str, str], digits: int) -> list[str]:
    cells = {(r["trained_with"], r["evaluated_with"]): r for r in table}
    humans = [s.label for s in config.evaluated]
    heldout = {s.label for s in config.heldout_humans}
    header = [f"{ids[h]}{' †' if h in heldout else ''}" for h in humans]
    lines = ["| robot trained beside | " + " | ".join(header) + " |",
             "|---|" + "---|" * len(humans)]
    for robot in (*(s.label for s in config.train_humans), GREEDY):
        shown = []
        for human in humans:
            r = cells.get((robot, human))
            if r is None:
                text = "n/a"
            elif r["seeds"] == 1:  # no spread to show
                text = f"{r[metric]:.{digits}f}"
            else:
                text = f"{r[metric]:.{digits}f} ± {r[f'{metric}_std']:.{digits}f}"
            shown.append(f"**{text}**" if robot == human and r is not None else text)
        name = "greedy robot (untrained)" if robot == GREEDY else ids[robot]
        lines.append(f"| {name} | " + " | ".join(shown) + " |")
    return lines


def write_cross_play_report(out: Path) -> Path:
    """``report.md`` and ``matrix.csv`` from the trials in ``out`` that are complete under the
    configuration ``cross_play.json`` records."""
    facts = json.loads((out / "cross_play.json").read_text(encoding="utf-8"))
    config = read_config(out)
    trials = config.trials()
    complete = [t for t in trials if runner.is_complete(out, t)]
    missing = [t.name for t in trials if t not in complete]
    logs, ignored = runner.recorded_logs(out, lambda _, rows: rows,
                                         names=[t.name for t in complete], columns=COLUMNS)
    rows = [row for log in logs for row in log]
    folder = terminal_safe(str(out / "trials"))
    if not rows:
        raise StudyError(f"{terminal_safe(str(out))}: no cross-play trial results in {folder}")
    if missing or ignored:
        warnings.warn(f"{folder}: {len(missing)} trial(s) not complete under the recorded "
                      "configuration are left out of the report: "
                      + ", ".join([*missing, *ignored][:5]), stacklevel=2)
    table = cross_play_matrix(config, rows)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=MATRIX_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(table)
    write_atomically(out / "matrix.csv", buffer.getvalue())

    problem = load_problem(config.problem)
    ids = {s.label: f"H{i + 1}" for i, s in enumerate(config.evaluated)}
    records = [runner.vouched_record(runner.trial_paths(out, t)[0]) or {} for t in complete]
    compute = sum(float(r.get("wall_time_s", 0.0)) for r in records)
    rules = config.rules.label()
    lines = [
        f"# Cross-play: {markdown_text(problem.name)}",
        "",
        f"{len(config.seeds)} seed(s); per seed and training human a robot trained for "
        f"{config.robot_steps} steps on `RobotAssist-v0` beside that human (MaskablePPO), then "
        f"played {config.episodes} evaluation episodes beside every human below "
        f"({'stochastic' if config.rules.stochastic else 'deterministic'} task times; {rules}). "
        "Every robot played the same episodes (episode seed 10000 · seed + episode). "
        "Cells: mean ± std over seeds of the per-seed means (the mean alone for one "
        "seed); rows: the human the robot trained "
        "beside; columns: the human it played beside; **bold**: its own training human; "
        "† held-out: no robot trained beside that human. The greedy robot (critical path "
        "first, untrained) is the reference row.",
        "",
        "## Humans",
        "",
        "| id | model and options | role |",
        "|---|---|---|",
    ]
    heldout = {s.label for s in config.heldout_humans}
    for spec in config.evaluated:
        role = "held out" if spec.label in heldout else "trained beside"
        lines.append(f"| {ids[spec.label]} | `{terminal_safe(spec.label)}` | {role} |")
    for title, metric, digits in (("Makespan [t.u.]", "makespan", 2),
                                  ("Unwanted rate", "unwanted", 2),
                                  ("Peak fatigue", "peak_fatigue", 3)):
        lines += ["", f"## {title}", "", *_matrix_lines(config, table, metric, ids, digits)]
    summary = own_partner_summary(config, table)
    lines += [
        "", "## Own partner vs other partners", "",
        "Mean makespan of each trained robot beside its own training human, beside the other "
        "training humans and beside the held-out humans; \"vs greedy\" is the same mean of the "
        "difference to the greedy robot beside the same humans (negative: the trained robot is "
        "quicker), which takes out how fast the humans themselves work.", "",
        "| robot trained beside | own | others | held out | own vs greedy | others vs greedy "
        "| held out vs greedy |", "|---|---|---|---|---|---|---|"]
    for entry in summary:
        lines.append(f"| {ids[entry['robot']]} | {_shown(entry['own'])} | "
                     f"{_shown(entry['other'])} | {_shown(entry['heldout'])} | "
                     f"{_shown(entry['own_vs_greedy'], sign=True)} | "
                     f"{_shown(entry['other_vs_greedy'], sign=True)} | "
                     f"{_shown(entry['heldout_vs_greedy'], sign=True)} |")
    overall = {key: _mean([e[key] for e in summary if e[key] is not None])
               for key in ("own_vs_greedy", "other_vs_greedy", "heldout_vs_greedy")}
    lines += ["", _verdict(overall), *_best_lines(config, table, ids)]
    lines += ["", f"Compute: {compute / 60:.1f} min over {len(complete)} trial(s) (last pass: "
              f"{facts.get('ran', 0)} trial(s) in {float(facts.get('wall_time_s', 0)) / 60:.1f} "
              f"min on {facts.get('jobs', 1)} worker(s)).", "",
              "Command:", "", "```sh", config.command(), "```"]
    write_atomically(out / "report.md", "\n".join(lines) + "\n")
    return out / "report.md"


def _verdict(overall: dict[str, float | None]) -> str:
    """One sentence on how the trained robots' margin over the greedy robot changes away
    from their own partner."""
    own, other, held = (overall[k] for k in ("own_vs_greedy", "other_vs_greedy",
                                             "heldout_vs_greedy"))
    if own is None:
        return ""
    text = (f"Averaged over the trained robots, the makespan minus the greedy robot's is "
            f"{own:+.2f} t.u. beside their own training human")
    if other is not None:
        text += f", {other:+.2f} beside the other training humans"
    if held is not None:
        text += f" and {held:+.2f} beside the held-out humans"
    worst = max((v for v in (other, held) if v is not None), default=None)
    if worst is None:
        return text + "."
    change = worst - own
    if change > 0:
        return text + (f": away from their own partner the robots lose up to {change:.2f} "
                       "t.u. of their margin.")
    return text + ": the robots keep their margin away from their own partner."


def _best_lines(config: CrossPlayConfig, table: list[dict[str, Any]],
                ids: dict[str, str]) -> list[str]:
    """Which robots are quickest beside each human (all of them on a tie), and whether the
    one trained there is among them."""
    best: list[str] = []
    own_wins = 0
    train = {s.label for s in config.train_humans}
    for spec in config.evaluated:
        column = [r for r in table if r["evaluated_with"] == spec.label]
        if not column:
            continue
        quickest = min(r["makespan"] for r in column)
        winners = [r["trained_with"] for r in column if r["makespan"] <= quickest + 1e-9]
        names = ", ".join("greedy" if w == GREEDY else ids[w] for w in winners)
        best.append(f"{ids[spec.label]}: {names} ({quickest:.2f})")
        own_wins += spec.label in train and spec.label in winners
    return ["", f"Quickest robot beside each human: {'; '.join(best)}. The robot trained beside "
            f"a training human is among the quickest beside it in {own_wins} of {len(train)} "
            "columns."]
