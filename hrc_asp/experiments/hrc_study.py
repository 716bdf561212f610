"""The human-robot experiment: who should do what, with a fatigued human beside the robot.

For each seed: train the robot on ``RobotAssist-v0`` and a shared robot-human policy on the
PettingZoo environment, then run evaluation episodes of five teams: the human alone (the
single-agent best wanted sequence), a random robot, a greedy robot (critical path first) and
the trained robot, each beside the simulated human, and the jointly trained pair. Each seed
is one trial of :mod:`hrc_asp.experiments.runner` (CSV of episodes plus a JSON record), so an
interrupted study resumes; the report gives makespan, unwanted rate and the human's peak
fatigue, mean ± std over seeds, and Gantt charts of the trained teams.
"""

from __future__ import annotations

import csv
import io
import json
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from hrc_asp.errors import ConfigurationError, StudyError
from hrc_asp.experiments import runner
from hrc_asp.experiments.runner import TrialOutput, signature_of
from hrc_asp.output import markdown_text, terminal_safe, write_atomically
from hrc_asp.problem.io import load_problem, problem_to_dict
from hrc_asp.seeding import check_seeds, trial_seeds
from hrc_asp.solver.dp import solve

METHODS = ("human alone", "random robot", "greedy robot", "trained robot", "trained pair")
COLUMNS = ("method", "seed", "episode", "makespan", "unwanted", "peak_fatigue",
           "invalid_actions", "conflicts", "sequence")
#: Part of every seed's signature: bump when a change alters the numbers of the robot's or the
#: pair's training, the team environment or the human models, so that older trials are rerun.
VERSION = 2


@dataclass(frozen=True)
class HRCStudyConfig:
    """What to run: problem, human model, seeds and budgets."""

    problem: str = "airplane"
    human_model: str | None = None  # None: the problem's [human] model
    human_options: dict[str, Any] = field(default_factory=dict)
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    robot_steps: int = 50_000
    joint_steps: int = 100_000
    episodes: int = 20
    stochastic: bool = False

    def __post_init__(self) -> None:
        if not self.seeds:
            raise ConfigurationError("at least one seed is needed")
        check_seeds(self.seeds)
        for name in ("robot_steps", "joint_steps", "episodes"):
            if getattr(self, name) < 1:
                raise ConfigurationError(f"{name} must be at least 1, got {getattr(self, name)}")

    def signature(self, seed: int) -> str:
        """Hash of everything that decides one seed's numbers (a stale trial is rerun)."""
        from hrc_asp.hrc.training import PAIR_COPIES, PPO_DEFAULTS

        return signature_of({**asdict(self), "seeds": None, "seed": seed, "version": VERSION,
                             "problem": problem_to_dict(load_problem(self.problem)),
                             "ppo": PPO_DEFAULTS, "pair_copies": PAIR_COPIES})


def _name(seed: int) -> str:
    return f"seed{seed:02d}"


def _log(out: Path, seed: int) -> Path:
    return out / "trials" / f"{_name(seed)}.csv"


@dataclass(frozen=True)
class HRCTrial:
    """One seed of the study (a :class:`~hrc_asp.experiments.runner.Trial`): train both
    learners, then evaluate the five teams."""

    columns: ClassVar[tuple[str, ...]] = COLUMNS

    config: HRCStudyConfig
    seed: int

    @property
    def name(self) -> str:
        return _name(self.seed)

    @property
    def expected_rows(self) -> int:
        """One row per team and evaluation episode."""
        return len(METHODS) * self.config.episodes

    def signature(self) -> str:
        return self.config.signature(self.seed)

    def identity(self) -> dict[str, Any]:
        return {"seed": self.seed}

    def produce(self, out: Path) -> TrialOutput:
        """Train both learners (saving them under ``out/policies``), evaluate the five teams."""
        import torch

        from hrc_asp.envs.hrc_assembly_v0 import parallel_env
        from hrc_asp.hrc.controllers import (
            greedy_robot,
            human_alone_episode,
            play_team_episode,
            policy_controller,
            random_controller,
            save_hrc_policy,
        )
        from hrc_asp.hrc.training import train_joint, train_robot

        config, seed = self.config, self.seed
        torch.set_num_threads(1)
        problem = load_problem(config.problem)
        solution = solve(problem)  # before training: a problem too large fails at once
        best = solution.best_wanted_sequence or solution.optimal_sequences[0]
        kwargs = {"human_model": config.human_model, "human_options": config.human_options,
                  "stochastic": config.stochastic}
        start = time.perf_counter()
        robot_model = train_robot(problem, config.robot_steps, seed, **kwargs)
        joint_model = train_joint(problem, config.joint_steps, seed, **kwargs)
        train_time = time.perf_counter() - start
        facts = {"problem": config.problem, "human_model": config.human_model,
                 "human_options": config.human_options, "stochastic": config.stochastic}
        save_hrc_policy(robot_model, out / "policies" / f"robot-seed{seed:02d}",
                        {**facts, "mode": "robot", "timesteps": config.robot_steps, "seed": seed})
        save_hrc_policy(joint_model, out / "policies" / f"pair-seed{seed:02d}",
                        {**facts, "mode": "pair", "timesteps": config.joint_steps, "seed": seed})

        greedy = greedy_robot(problem)
        robot_policy = policy_controller(robot_model)
        pair_policy = policy_controller(joint_model)
        teams: dict[str, Callable[[int], dict[str, Any]]] = {
            "human alone": lambda s: human_alone_episode(problem, config.human_model,
                                                         config.human_options, list(best), s,
                                                         config.stochastic),
            # The robot's generator is not the environment's (seeded with s too).
            "random robot": lambda s: play_team_episode(
                env, random_controller(np.random.default_rng(trial_seeds(s).learner)), None, s),
            "greedy robot": lambda s: play_team_episode(env, greedy, None, s),
            "trained robot": lambda s: play_team_episode(env, robot_policy, None, s),
            "trained pair": lambda s: play_team_episode(env, pair_policy, pair_policy, s),
        }
        env = parallel_env(problem=problem, invalid_action="raise", **kwargs)
        rows, gantt = [], {}
        for method, episode_fn in teams.items():
            for episode in range(config.episodes):
                summary = episode_fn(10_000 * seed + episode)
                if episode == 0:
                    gantt[method] = summary["schedule"]
                rows.append({"method": method, "seed": seed, "episode": episode,
                             "makespan": repr(float(summary["makespan"])),
                             "unwanted": int(summary["unwanted"]),
                             "peak_fatigue": repr(float(summary["peak_fatigue"])),
                             "invalid_actions": sum(summary.get("invalid_actions", {}).values()),
                             "conflicts": int(summary["conflicts"]),
                             "sequence": " ".join(map(str, summary["sequence"]))})
        return TrialOutput(rows, before={"train_time_s": train_time,
                                         "wall_time_s": time.perf_counter() - start},
                           after={"gantt_episode_0": gantt})


def is_complete(out: Path, config: HRCStudyConfig, seed: int) -> bool:
    """Whether the seed's trial is on disk, made with ``config``, with the log it recorded."""
    return runner.is_complete(out, HRCTrial(config, seed))


def run_seed(config: HRCStudyConfig, seed: int, out: Path) -> dict[str, Any]:
    """Train both learners for one seed, evaluate the five teams, write the trial."""
    return runner.run_trial(HRCTrial(config, seed), out)


def _run_seed_trial(trial: HRCTrial, out: Path) -> dict[str, Any]:
    return run_seed(trial.config, trial.seed, out)


def run_hrc_study(config: HRCStudyConfig, out: Path, jobs: int | None = None,
                  on_done: Callable[[int, dict[str, Any] | None], None] | None = None,
                  backend: runner.Backend = "local", address: str | None = None,
                  ) -> dict[str, Any]:
    """Run every seed not yet complete in ``out`` (in parallel over ``jobs`` processes).

    ``on_done(seed, record)`` is called after each seed (``record`` is None for a seed that
    was already complete). ``backend`` and ``address``: as for
    :func:`~hrc_asp.experiments.runner.run_trials`.
    """
    def done(trial: HRCTrial, record: dict[str, Any] | None) -> None:
        if on_done is not None:
            on_done(trial.seed, record)

    trials = [HRCTrial(config, seed) for seed in config.seeds]
    ran = runner.run_trials(trials, out, jobs, done, run=_run_seed_trial, backend=backend,
                            address=address)
    facts = {"config": asdict(config), "ran": ran.ran, "jobs": ran.jobs,
             "wall_time_s": ran.wall_time_s}
    runner.write_json(out / "hrc_study.json", facts)
    return facts


def recorded_results(out: Path, seeds: tuple[int, ...]) -> tuple[list[dict[str, Any]], list[str]]:
    """The episode rows of every seed whose trial is recorded, and the names of the seeds'
    logs that are not (no record, another file than recorded, unreadable)."""
    per_seed, ignored = runner.recorded_logs(out, lambda _, rows: rows,
                                             names=map(_name, seeds), columns=COLUMNS)
    return [row for rows in per_seed for row in rows], ignored


def read_results(out: Path, seeds: tuple[int, ...]) -> list[dict[str, Any]]:
    """:func:`recorded_results`' rows; one warning names the logs left out, if any."""
    rows, ignored = recorded_results(out, seeds)
    if ignored:
        warnings.warn(f"{terminal_safe(out / 'trials')}: {runner.ignored_note(ignored)}",
                      stacklevel=2)
    return rows


def summarize_hrc(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per method: mean ± std over seeds of the per-seed means."""
    table = []
    for method in METHODS:
        per_seed: dict[str, list[list[float]]] = {}
        for row in rows:
            if row["method"] == method:
                values = per_seed.setdefault(row["seed"], [[], [], [], []])
                values[0].append(float(row["makespan"]))
                values[1].append(float(row["unwanted"]))
                values[2].append(float(row["peak_fatigue"]))
                values[3].append(float(row["conflicts"]))
        if not per_seed:
            continue
        means = np.array([[np.mean(v) for v in values] for values in per_seed.values()])
        invalid = sum(int(r["invalid_actions"]) for r in rows if r["method"] == method)
        table.append({"method": method, "seeds": len(per_seed),
                      "makespan": means[:, 0].mean(), "makespan_std": means[:, 0].std(),
                      "unwanted": means[:, 1].mean(), "unwanted_std": means[:, 1].std(),
                      "peak_fatigue": means[:, 2].mean(), "peak_fatigue_std": means[:, 2].std(),
                      "invalid_actions": invalid,
                      "conflicts": means[:, 3].mean(), "conflicts_std": means[:, 3].std()})
    return table


def write_hrc_report(out: Path) -> Path:
    """``report.md``, ``summary.csv`` and Gantt charts from the trials in ``out``."""
    from hrc_asp.envs.gantt import save_gantt

    facts = json.loads((out / "hrc_study.json").read_text())
    config = facts["config"]
    seeds = tuple(config["seeds"])
    rows, ignored = recorded_results(out, seeds)
    trials = terminal_safe(str(out / "trials"))
    if not rows:
        raise StudyError(f"{terminal_safe(str(out))}: no HRC trial results in {trials}"
                         + (f" ({runner.ignored_note(ignored)})" if ignored else ""))
    if ignored:
        warnings.warn(f"{trials}: {runner.ignored_note(ignored)}", stacklevel=2)
    table = summarize_hrc(rows)
    problem = load_problem(config["problem"])
    human = config["human_model"] or problem.human_options.get("model", "preference")
    lines = [
        f"# Human-robot study: {markdown_text(problem.name)}, {markdown_text(str(human))} human",
        "",
        f"{len(seeds)} seeds; per seed the robot trained for {config['robot_steps']} steps on "
        f"`RobotAssist-v0` and the shared pair policy for {config['joint_steps']} steps "
        "(SuperSuit + MaskablePPO; steps of all agent slots together); "
        f"{config['episodes']} evaluation episodes per team and "
        f"seed ({'stochastic' if config['stochastic'] else 'deterministic'} task times). "
        "Mean ± std over seeds of the per-seed means; unwanted is the share of assemblies "
        "the human judged unwanted; conflicts: times per episode both picked the same task.",
        "",
        "| team | makespan [t.u.] | unwanted rate | peak fatigue | conflicts | invalid actions |",
        "|---|---|---|---|---|---|",
    ]
    for r in table:
        lines.append(f"| {r['method']} | {r['makespan']:.2f} ± {r['makespan_std']:.2f} | "
                     f"{r['unwanted']:.2f} ± {r['unwanted_std']:.2f} | "
                     f"{r['peak_fatigue']:.3f} ± {r['peak_fatigue_std']:.3f} | "
                     f"{r['conflicts']:.2f} ± {r['conflicts_std']:.2f} | "
                     f"{r['invalid_actions']} |")
    # The Gantt charts: the first seed whose trial is recorded (its rows were read above).
    shown, record = next((s, r) for s in seeds
                         if (r := runner.vouched_record(_log(out, s))) is not None)
    lines += ["", f"Wall time: {facts['wall_time_s'] / 60:.1f} min for {facts['ran']} seed(s) "
              f"on {facts['jobs']} worker(s).", "", "## Gantt charts (seed "
              f"{shown}, first evaluation episode)", ""]
    for method in ("trained pair", "trained robot", "human alone"):
        schedule = record["gantt_episode_0"].get(method)
        if schedule is None:
            continue
        slug = method.replace(" ", "_")
        end = max((e for rows_ in schedule.values() for _, _, e in rows_), default=0.0)
        save_gantt(out / "figures" / f"gantt_{slug}.png",
                   {agent: [tuple(x) for x in rows_] for agent, rows_ in schedule.items()},
                   f"{method}: makespan {end:.1f} t.u.", end)
        lines.append(f"![{method}](figures/gantt_{slug}.png)")
    text = "\n".join(lines) + "\n"
    write_atomically(out / "report.md", text)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(table[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(table)
    write_atomically(out / "summary.csv", buffer.getvalue())
    return out / "report.md"
