"""One seed of the team study: train the robot and the pair, then evaluate the five teams.

An :class:`HRCTrial` is a :class:`~hrc_asp.experiments.runner.Trial` (a CSV of episodes and a
JSON record, so an interrupted study resumes); :func:`recorded_results` reads the logs back.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from hrc_asp.errors import ProblemError
from hrc_asp.experiments import runner
from hrc_asp.experiments.runner import TrialOutput, signature_of
from hrc_asp.humans.fatigue import over_limit
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.policies.team.evaluate import judged_unwanted
from hrc_asp.problem.io import load_problem, problem_to_dict
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.seeding import trial_seeds
from hrc_asp.solver.dp import solve
from hrc_asp.solver.select import solve_reference

METHODS = ("human alone", "random robot", "greedy robot", "trained robot", "trained pair")
COLUMNS = ("method", "seed", "episode", "makespan", "unwanted", "peak_fatigue",
           "fatigue_violation", "rests", "invalid_actions", "conflicts", "sequence")
#: Part of every seed's signature: bump when a change alters the numbers of the robot's or the
#: pair's training, the team environment or the human models, so that older trials are rerun.
VERSION = 3


def trial_name(seed: int) -> str:
    """The file name of a seed's trial under ``trials/`` (without suffix)."""
    return f"seed{seed:02d}"


def trial_log(out: Path, seed: int) -> Path:
    """A seed's episode log in the study folder ``out``."""
    return out / "trials" / f"{trial_name(seed)}.csv"


@dataclass(frozen=True, kw_only=True)
class HRCTrial:
    """One seed of the study (a :class:`~hrc_asp.experiments.runner.Trial`): train both
    learners, then evaluate the five teams (the fields as in
    :class:`~hrc_asp.experiments.teams.config.HRCStudyConfig`)."""

    columns: ClassVar[tuple[str, ...]] = COLUMNS

    seed: int
    problem: str
    human_model: str | None
    human_options: dict[str, Any] = field(hash=False)
    rules: TeamRules
    robot_steps: int
    joint_steps: int
    episodes: int

    @property
    def name(self) -> str:
        return trial_name(self.seed)

    @property
    def expected_rows(self) -> int:
        """One row per team and evaluation episode."""
        return len(METHODS) * self.episodes

    def signature(self) -> str:
        """Hash of everything that decides the seed's numbers (a stale trial is rerun)."""
        from hrc_asp.policies.team.ppo import PairPPO, RobotPPO

        return signature_of({
            "human_model": self.human_model, "human_options": self.human_options,
            "robot_steps": self.robot_steps, "joint_steps": self.joint_steps,
            "episodes": self.episodes, **self.rules.as_dict(), "seed": self.seed,
            "version": VERSION, "problem": problem_to_dict(load_problem(self.problem)),
            "ppo": dict(RobotPPO.defaults), "pair_copies": PairPPO.copies})

    def identity(self) -> dict[str, Any]:
        return {"seed": self.seed}

    def produce(self, out: Path) -> TrialOutput:
        """Train both learners (saving them under ``out/policies``), evaluate the five teams."""
        import torch

        from hrc_asp.envs.hrc_assembly_v0 import parallel_env
        from hrc_asp.policies.baselines import RandomPolicy
        from hrc_asp.policies.team.baselines import GreedyRobotPolicy
        from hrc_asp.policies.team.evaluate import (
            human_alone_episode,
            play_team_episode,
        )
        from hrc_asp.policies.team.ppo import PairPPO, RobotPPO

        seed = self.seed
        torch.set_num_threads(1)
        problem = load_problem(self.problem)
        best = human_alone_sequence(problem)  # before training: one that fails fails at once
        kwargs = {"human_model": self.human_model, "human_options": self.human_options,
                  "rules": self.rules}
        start = time.perf_counter()
        robot = RobotPPO(problem, seed, env_kwargs=kwargs).learn(steps=self.robot_steps)
        pair = PairPPO(problem, seed, env_kwargs=kwargs).learn(steps=self.joint_steps)
        train_time = time.perf_counter() - start
        facts = {"problem": self.problem, "human_model": self.human_model,
                 "human_options": self.human_options, **self.rules.as_dict()}
        for result in (robot, pair):
            trained_on = result.policy.trained_on or {}
            result.policy.save(out / "policies" / f"{trained_on['mode']}-seed{seed:02d}",
                               trained_on={**facts, **trained_on})

        greedy = GreedyRobotPolicy(problem)
        robot_policy, pair_policy = robot.policy, pair.policy

        def team_episode(robot: Any, human: Any, s: int) -> dict[str, Any]:
            return {**play_team_episode(env, robot, human, s),
                    "fatigue_limit": env.team.human.fatigue_limit}  # a drawn human's own

        teams: dict[str, Callable[[int], dict[str, Any]]] = {
            "human alone": lambda s: human_alone_episode(
                problem, self.human_model, self.human_options, list(best), s, self.rules),
            # The robot's generator is not the environment's (seeded with s too).
            "random robot": lambda s: team_episode(RandomPolicy(trial_seeds(s).learner), None, s),
            "greedy robot": lambda s: team_episode(greedy, None, s),
            "trained robot": lambda s: team_episode(robot_policy, None, s),
            "trained pair": lambda s: team_episode(pair_policy, pair_policy, s),
        }
        env = parallel_env(problem=problem, invalid_action="raise", **kwargs)
        rows, gantt, fatigue, limits = [], {}, {}, {}
        for method, episode_fn in teams.items():
            for episode in range(self.episodes):
                summary = episode_fn(10_000 * seed + episode)
                limit = summary["fatigue_limit"]
                if episode == 0:
                    gantt[method] = summary["schedule"]
                    fatigue[method] = summary["fatigue_trace"]
                    limits[method] = None if limit is None else float(limit)
                rows.append(episode_row(method, seed, episode, summary))
        return TrialOutput(rows, before={"train_time_s": train_time,
                                         "wall_time_s": time.perf_counter() - start},
                           after={"gantt_episode_0": gantt, "fatigue_episode_0": fatigue,
                                  "fatigue_limit_episode_0": limits})


def human_alone_sequence(problem: AssemblyProblem) -> tuple[int, ...]:
    """The task ids the human alone does: the single-agent best wanted sequence (the exact DP's
    where it takes the problem, else the bounded search's, within its deterministic work
    budget, so the same every run); the quickest sequence when every one is unwanted."""
    reference = solve_reference(problem)
    if reference.sequence is not None:
        return tuple(reference.sequence)
    if reference.method == "dp":
        return tuple(solve(problem).optimal_sequences[0])
    raise ProblemError(f"{problem.source}: the bounded search found no wanted sequence for "
                       f"the human alone ({reference.status}) and the DP does not take "
                       f"the problem")


def episode_row(method: str, seed: int, episode: int, summary: dict[str, Any]) -> dict[str, Any]:
    """One row of a seed's episode log (:data:`COLUMNS`) from a team episode's summary (with
    the human's ``fatigue_limit``)."""
    return {"method": method, "seed": seed, "episode": episode,
            "makespan": repr(float(summary["makespan"])),
            "unwanted": int(judged_unwanted(summary, f"{method}, seed {seed}, episode {episode}")),
            "peak_fatigue": repr(float(summary["peak_fatigue"])),
            "fatigue_violation": int(over_limit(summary["peak_fatigue"],
                                                summary["fatigue_limit"])),
            "rests": int(summary["rests"]),
            "invalid_actions": sum(summary.get("invalid_actions", {}).values()),
            "conflicts": int(summary["conflicts"]),
            "sequence": " ".join(map(str, summary["sequence"]))}


def recorded_results(out: Path, seeds: tuple[int, ...]) -> tuple[list[dict[str, Any]], list[str]]:
    """The episode rows of every seed whose trial is recorded, and the names of the seeds'
    logs that are not (no record, another file than recorded, unreadable)."""
    per_seed, ignored = runner.recorded_logs(out, lambda _, rows: rows,
                                             names=map(trial_name, seeds), columns=COLUMNS)
    return [row for rows in per_seed for row in rows], ignored


def read_results(out: Path, seeds: tuple[int, ...]) -> list[dict[str, Any]]:
    """:func:`recorded_results`' rows; one warning names the logs left out, if any."""
    rows, ignored = recorded_results(out, seeds)
    runner.warn_ignored(out, ignored)
    return rows


