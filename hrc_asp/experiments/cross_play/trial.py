"""One robot of a cross-play study: trained beside one human (or the untrained greedy robot),
then evaluated beside every human of the study.

Every robot sees the same evaluation episodes (episode seed ``10000 * seed + episode``), so the
cells of one column of the matrix differ only by the robot.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from hrc_asp.experiments.cross_play.humans import HumanSpec
from hrc_asp.experiments.runner import TrialOutput, signature_of
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.problem.io import load_problem, problem_to_dict

#: The robot row of the untrained reference.
GREEDY = "greedy robot"
COLUMNS = ("robot", "evaluated_with", "seed", "episode", "makespan", "unwanted",
           "peak_fatigue", "conflicts", "rests", "invalid_actions")
#: Part of every trial's signature: bump when a change alters a trial's numbers (training,
#: the team environment, the human models, the evaluation), so that older trials are rerun.
VERSION = 1


def _slug(label: str) -> str:
    """A file name for a spec: its text's letters and digits, and a hash of the whole."""
    stem = re.sub(r"[^A-Za-z0-9]+", "-", label).strip("-")[:40].rstrip("-")
    return f"{stem}-{signature_of({'label': label})[:6]}"


@dataclass(frozen=True, kw_only=True)
class CrossPlayTrial:
    """One robot of one seed (a :class:`~hrc_asp.experiments.runner.Trial`): trained beside
    ``trained_with`` (None: the greedy robot, not trained) for ``robot_steps``, then evaluated
    for ``episodes`` beside every human of ``evaluated`` (the other fields as in
    :class:`~hrc_asp.experiments.cross_play.config.CrossPlayConfig`)."""

    columns: ClassVar[tuple[str, ...]] = COLUMNS

    seed: int
    trained_with: HumanSpec | None
    evaluated: tuple[HumanSpec, ...]
    problem: str
    robot_steps: int
    episodes: int
    rules: TeamRules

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
        return len(self.evaluated) * self.episodes

    def signature(self) -> str:
        """Hash of everything that decides this trial's numbers."""
        facts: dict[str, Any] = {
            "version": VERSION, "seed": self.seed, "robot": self.robot,
            "problem": problem_to_dict(load_problem(self.problem)),
            "evaluated_with": [s.as_dict() for s in self.evaluated],
            "episodes": self.episodes, "rules": self.rules.as_dict()}
        if self.trained_with is not None:
            from hrc_asp.policies.team.ppo import RobotPPO

            facts |= {"trained_with": self.trained_with.as_dict(),
                      "robot_steps": self.robot_steps, "ppo": dict(RobotPPO.defaults)}
        return signature_of(facts)

    def identity(self) -> dict[str, Any]:
        return {"seed": self.seed, "robot": self.robot}

    def produce(self, out: Path) -> TrialOutput:
        """Train the robot (saved under ``out/policies``), evaluate it beside every human."""
        from hrc_asp.envs.hrc_assembly_v0 import parallel_env
        from hrc_asp.policies.base import Policy
        from hrc_asp.policies.team.baselines import GreedyRobotPolicy
        from hrc_asp.policies.team.evaluate import judged_unwanted, play_team_episode

        seed, spec = self.seed, self.trained_with
        problem = load_problem(self.problem)
        start = time.perf_counter()
        robot: Policy
        if spec is None:
            robot = GreedyRobotPolicy(problem)
        else:
            import torch

            from hrc_asp.policies.team.ppo import RobotPPO

            torch.set_num_threads(1)
            facts = {"human_model": spec.model, "human_options": spec.kwargs}
            learner = RobotPPO(problem, seed, env_kwargs={**facts, "rules": self.rules})
            robot = learner.learn(steps=self.robot_steps).policy
            robot.save(out / "policies" / f"robot-{self.name}",
                       trained_on={"problem": self.problem, **facts, **self.rules.as_dict(),
                                   **(robot.trained_on or {})})
        train_time = time.perf_counter() - start
        rows = []
        for human in self.evaluated:
            env = parallel_env(problem=problem, human_model=human.model,
                               human_options=human.kwargs, rules=self.rules,
                               invalid_action="raise")
            for episode in range(self.episodes):
                summary = play_team_episode(env, robot, None, 10_000 * seed + episode)
                rows.append({"robot": self.robot, "evaluated_with": human.label, "seed": seed,
                             "episode": episode,
                             "makespan": repr(float(summary["makespan"])),
                             "unwanted": int(judged_unwanted(
                                 summary, f"{human.label}, seed {seed}, episode {episode}")),
                             "peak_fatigue": repr(float(summary["peak_fatigue"])),
                             "conflicts": int(summary["conflicts"]),
                             "rests": int(summary["rests"]),
                             "invalid_actions": sum(summary.get("invalid_actions",
                                                                {}).values())})
        return TrialOutput(rows, before={"train_time_s": train_time,
                                         "wall_time_s": time.perf_counter() - start})
