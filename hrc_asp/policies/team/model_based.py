"""``robot-model-based``: a robot that infers its partner online and plans against it.

Each new partner starts from the family's prior
(:mod:`~hrc_asp.policies.team.model_based_family`), not from any training beside it. At each
of its decisions on ``RobotAssist-v0`` the robot

1. updates its posterior (:class:`~hrc_asp.policies.team.model_based_posterior.
   PartnerPosterior`) with what it saw since its last decision: the human's task choices,
   durations and rests, its fatigue, and at the end of an assembly the verdict;
2. draws ``partners`` particles by weight (with ``explore``, all of one choice model per
   assembly, drawn from its posterior at the assembly's start), builds each as a human
   model beside a copy of the team in the observed state
   (:mod:`~hrc_asp.policies.team.model_based_sim`), and takes the action of least mean cost
   (:mod:`~hrc_asp.policies.team.model_based_planner`: the best continuation beside each
   partner on small problems, the greedy robot's rollout on large ones).

It reads only the team's observable state (:class:`~hrc_asp.policies.team.model_based_sim.
TeamView`): never the human model's options, class or generator. Its policy plans against the
final posterior; it acts from the observation vector too, where the order of the tasks done
before the last one (which only the preference rules read) is taken as their index order.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from hrc_asp.errors import PolicyFileError
from hrc_asp.mdp.agents import HUMAN, ROBOT
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import Work
from hrc_asp.policies.base import Policy, Progress, TrainResult
from hrc_asp.policies.team.baselines import observation_vector
from hrc_asp.policies.team.envs import Problem, robot_env
from hrc_asp.policies.team.learner import TeamLearner
from hrc_asp.policies.team.model_based_family import CHOICES, FATIGUED, RATE, describe, partner
from hrc_asp.policies.team.model_based_planner import Planner
from hrc_asp.policies.team.model_based_posterior import PartnerPosterior
from hrc_asp.policies.team.model_based_sim import TeamSimulator, TeamView
from hrc_asp.policies.team.records import TeamEpisodeRecord, team_record
from hrc_asp.policies.telemetry import Telemetry
from hrc_asp.problem.model import AssemblyProblem


class ModelBasedRobotPolicy(Policy):
    """Plans each robot action against partners drawn from a posterior over the family."""

    algorithm: ClassVar[str] = "robot-model-based"

    def __init__(self, problem: AssemblyProblem, rules: TeamRules | None,
                 posterior: PartnerPosterior, planner: Planner, partners: int,
                 rng: np.random.Generator) -> None:
        self.problem = problem
        self.rules = rules
        self.posterior = posterior
        self.planner = planner
        self.partners = partners
        self.rng = rng
        #: The choice model every partner of this assembly is drawn with (None: each its
        #: own, from the posterior); see :meth:`RobotModelBased._learn`.
        self.choice: int | None = None

    def plan(self, view: TeamView) -> int:
        """The action of least expected cost in the observed state ``view``."""
        sim, posterior = self.planner.simulator, self.posterior
        drawn: dict[tuple[int, int], int] = {}
        for pair in posterior.sample(self.partners, self.rng, self.choice):
            drawn[pair] = drawn.get(pair, 0) + 1
        teams = []
        for index, choice in drawn:
            row = posterior.values[index]
            human = partner(self.problem, row, choice)
            seed = int(self.rng.integers(2**63))
            teams.append(sim.team_at(view, human, float(row[RATE]),
                                     np.random.default_rng(seed)))
        # the plain fatigued human never draws
        draws = [CHOICES[choice].kind != FATIGUED for _, choice in drawn]
        return self.planner.choose(teams, list(drawn.values()), draws)

    def act(self, observation: Any, action_mask: np.ndarray) -> int:
        mask = np.asarray(action_mask, dtype=bool)
        tasks = np.flatnonzero(mask[:-1])
        if not tasks.size:
            return len(mask) - 1
        view = view_from_observation(self.problem, observation_vector(observation))
        action = self.plan(view)
        return action if mask[action] else int(tasks[0])

    def expected_spaces(self) -> tuple[gym.Space | None, gym.Space | None]:
        return None, gym.spaces.Discrete(self.problem.n_tasks + 1)

    def _save_model(self, folder: Path) -> dict[str, Any]:
        raise PolicyFileError(f"{folder}: a {self.algorithm} policy is its posterior over one "
                              "partner, learned beside it; it is not saved (train it beside "
                              "the partner instead)")

    def belief(self) -> dict[str, Any]:
        """The posterior's mean of each field and its most probable particle."""
        posterior = self.posterior
        best = int(np.argmax(posterior.weights))
        choice = int(np.argmax(posterior.choice_log[best]))
        return {"mean": posterior.mean(), "kinds": posterior.kinds(),
                "map": describe(posterior.values[best], choice),
                "effective_size": posterior.effective_size()}


def view_from_observation(problem: AssemblyProblem, vector: np.ndarray) -> TeamView:
    """The observable state the robot's observation vector holds (the team observation's
    layout): the done set, the human's running task and remaining time, the clock, the
    fatigue, the last task; the tasks done before the last are put in index order."""
    n, tools = problem.n_tasks, problem.n_tools
    scale = float(sum(max(h, r) for h, r in zip(problem.base_times, problem.robot_times,
                                                  strict=True)))
    others = [len(a.labels) + 1 for a in problem.times.attributes[1:]]
    k = 2 * n + 2 * tools + 2 + 2 * sum(others)
    done = [a for a in range(n) if vector[a] > 0.5]
    clock = float(vector[-1]) * scale
    last = np.flatnonzero(vector[k + 4:k + 4 + n] > 0.5)
    order = [a for a in done if not (last.size and a == last[0])]
    works = [Work(HUMAN, a, 0.0, 0.0) for a in order]
    running = np.flatnonzero(vector[n:2 * n] > 0.5)
    if last.size and last[0] in done:
        works.append(Work(HUMAN, int(last[0]), 0.0, 0.0))
    if running.size:
        works.append(Work(HUMAN, int(running[0]), clock, clock + float(vector[k]) * scale))
    fatigue = float(vector[k + 2])
    setups = {}
    for agent, tool_at, own in ((ROBOT, 2 * n, 0), (HUMAN, 2 * n + tools + 1, 1)):
        held = [int(np.argmax(vector[tool_at:tool_at + tools + 1]))]
        start = 2 * n + 2 * tools + 2
        for size in others:  # each attribute beside the tool: the robot's, then the human's
            at = start + own * size
            held.append(int(np.argmax(vector[at:at + size])))
            start += 2 * size
        known = problem.times.setups
        setups[agent] = known.index(tuple(held)) if tuple(held) in known else 0
    return TeamView(clock, sum(1 << a for a in done), tuple(works), fatigue, fatigue, setups)


def prior_policy(problem: AssemblyProblem, rules: TeamRules, hyperparameters: dict[str, Any],
                 rng: np.random.Generator) -> ModelBasedRobotPolicy:
    """The model-based robot before it has seen its partner: a posterior at the family's prior
    and its planner (``hyperparameters``: every one of :attr:`RobotModelBased.defaults`)."""
    hp = hyperparameters
    posterior = PartnerPosterior(problem, rules, int(hp["particles"]), rng,
                                 noise=hp["noise"], duration_error=hp["duration_error"],
                                 fatigue_error=hp["fatigue_error"])
    # The simulator's template holds a particle; each copy gets its own partner.
    sim = TeamSimulator(problem, rules, partner(problem, posterior.values[0], 0))
    planner = Planner(sim, unwanted_price=hp["unwanted_price"],
                      search_tasks=hp["search_tasks"], max_waits=hp["max_waits"])
    return ModelBasedRobotPolicy(problem, rules, posterior, planner, int(hp["partners"]), rng)


class RobotModelBased(TeamLearner):
    """The model-based robot on ``RobotAssist-v0``: a posterior over its partner from what it
    observes, and a plan against partners drawn from it (module docstring).

    Hyperparameters: ``particles`` (the posterior's size), ``partners`` (drawn per decision),
    ``unwanted_price`` (time units), ``search_tasks`` (problems up to this size are searched,
    larger ones rolled out), ``max_waits`` (the robot's WAITs in a searched continuation),
    the likelihood's ``noise``, ``duration_error`` and ``fatigue_error``, and ``explore``:
    plan each assembly beside partners of one choice model drawn from its posterior
    (posterior sampling, so a plan that only pays beside an adaptive partner gets tried
    while the verdict on adaptation is open); off by default, each partner drawing its own
    (beside the adaptive human, 4 seeds, it measured 48.9 over assemblies 11-20 against
    48.0 without).
    """

    name: ClassVar[str] = "robot-model-based"
    policy_class: ClassVar[type[Policy]] = ModelBasedRobotPolicy
    defaults: ClassVar[dict[str, Any]] = {
        "particles": 200,
        "partners": 6,
        "unwanted_price": 1000.0,
        "search_tasks": 12,
        "max_waits": 3,
        "noise": 0.02,
        "duration_error": 0.01,
        "fatigue_error": 0.005,
        "explore": False,
    }

    @classmethod
    def make_env(cls, problem: Problem, **env_kwargs: Any) -> Any:
        return robot_env(cls.name, problem, cls.invalid_action, **env_kwargs)

    def _policy(self, env: gym.Env) -> ModelBasedRobotPolicy:
        return prior_policy(env.unwrapped.problem, env.unwrapped.team.rules,
                            self.hyperparameters, np.random.default_rng(self.seeds.learner))

    def _learn(self, budget: int, progress: Progress | None,
               telemetry: Telemetry | None) -> TrainResult:
        env = self.env_factory()
        policy = self._policy(env)
        team = env.unwrapped.team
        records: list[TeamEpisodeRecord] = []
        _, info = env.reset(seed=self.seeds.env)
        explore = bool(self.hyperparameters["explore"])
        if explore:
            policy.choice = policy.posterior.sample_choice(policy.rng)
        taken = episode_steps = 0
        episode_return = 0.0
        view = TeamView.of(team)
        while taken < budget:
            action = policy.plan(view)
            _, reward, terminated, truncated, info = env.step(action)
            after = TeamView.of(team)
            policy.posterior.update(view, action, after)
            taken += 1
            episode_steps += 1
            episode_return += float(reward)
            if progress is not None:
                progress.update(1)
            if terminated or truncated:
                if terminated:
                    policy.posterior.judge(after, bool(info["unwanted"]))
                record = team_record(len(records), info, episode_steps, episode_return)
                records.append(record)
                if telemetry is not None:
                    for key in ("reward", "makespan", "peak_fatigue", "unwanted"):
                        telemetry.record(f"episode/{key}", getattr(record, key))
                    telemetry.dump(taken)
                env.reset()
                if explore:
                    policy.choice = policy.posterior.sample_choice(policy.rng)
                episode_steps, episode_return = 0, 0.0
                after = TeamView.of(team)
            view = after
        policy.choice = None
        policy.trained_on = {"mode": "robot", "timesteps": budget, "seed": self.seed}
        return TrainResult(self.name, policy, records, dict(self.hyperparameters),
                           policy.belief())


__all__ = ["ModelBasedRobotPolicy", "RobotModelBased", "view_from_observation"]
