"""The best response: the robot's best decisions beside a fixed simulated human.

:func:`solve_best_response` answers what the robot alone can achieve beside a *given* human,
the reference a robot learner on ``RobotAssist-v0`` is measured against (the team optimum of
:func:`~hrc_asp.solver.team.solve_team` chooses the human's moves too). The human acts by its
own model exactly as in ``RobotAssist-v0``: at every team step the robot acts first, the human
model chooses seeing the robot's action (:meth:`TeamAssembly.simulated_human_action
<hrc_asp.mdp.team.TeamAssembly.simulated_human_action>`), and the steps where the robot can
only WAIT are played through, so each edge of the search is one ``RobotAssist-v0`` step and
the answer's ``actions`` replay there. Task times are deterministic (the rules'
:meth:`~hrc_asp.mdp.rules.TeamRules.deterministic`).

The objective is lexicographic: fewest unwanted assemblies (the human's verdict), then the
least makespan. An unwanted assembly is a solution here (the robot may be unable to prevent
one), only a worse one than every wanted assembly.

**A deterministic human** (one whose choices never draw from the environment's generator:
the fatigued human and its presets, the preference human, the adaptive human with
adaptability 0 or 1, a randomized human whose options are all fixed): a depth-first
branch-and-bound over the robot's decisions, cut by the team optimum's lower bound
(:class:`~hrc_asp.solver.team_search.TeamBound`). Where the human model promises
:attr:`~hrc_asp.humans.base.Pruning.dominance` and chooses by one of the built-in rules (which
read the state of :func:`~hrc_asp.solver.team_search.dominance_key`, never the clock), a node
is also cut when a node of the same key was reached no later, no more tired and not judged
unwanted where it is not: its future is the same moves shifted in time. With that promise a
start that breaks a preference rule (or a peak fatigue over the limit, with
:attr:`~hrc_asp.humans.base.Pruning.fatigue_verdict`) counts as unwanted in the bound.

**A stochastic human** (Boltzmann-rational, randomized, adaptive with ``0 < adaptability <
1``) needs ``samples=K``: ``K`` episodes with common random numbers, sample ``k`` driven by
the generator ``numpy.random.default_rng(sample_seeds[k])`` (the seeds drawn from
``SeedSequence(seed)``; ``RobotAssist-v0`` reset with ``seed=sample_seeds[k]`` plays the same
episode), each search node holding its own copy of each sample's generator. The robot is
non-anticipative: it acts on what it has observed (the team's starts with agents, start and
end times, the done set, the clock and the human's fatigue, all of its history), so the
samples that agree on all of that get one action. The search is an AND-OR branch-and-bound:
at a decision the robot picks one action for the samples it cannot tell apart (OR); the
samples then split by what the robot observes next, and each part is solved on its own
(AND); the objective is the sum over the samples (unwanted count, then total makespan), so
the parts add up. *Optimal* there means optimal for that fixed sample: no non-anticipative
robot policy has fewer unwanted episodes among those ``K``, or as few and a smaller mean
makespan. It estimates the best response's expected makespan, with the sampling error of
``K`` episodes (and an optimistic bias: the policy is fitted to them).

A stochastic human is detected by its draws: a search without ``samples`` watches the
generator the human was reset with, and the first draw is a :class:`StochasticHumanError` (a
:class:`~hrc_asp.errors.ConfigurationError`) that asks for ``samples``. (A model that draws
from a generator of its own, not the environment's, cannot be detected and must not be used
without ``samples``.)

Past ``time_limit`` the search returns the best policy found (the first incumbent is the best
of three greedy rollouts: the robot taking the task with the longest chain after it, the one
of the most ergonomic work for the human, or the one of the least bound; an interrupted
search completes every open decision by the bound's rollout) with ``optimal=False`` and the
proven bound: no robot policy has fewer unwanted than ``unwanted_lower_bound``, nor that
many with a mean makespan below ``lower_bound``. Beside a deterministic human on more than
:data:`TEAM_BOUND_TASKS` tasks the search gets :data:`TEAM_BOUND_SHARE` less of the limit, and
a wanted answer's bound is raised to the team optimum's CP-SAT bound where that is higher
(:func:`~hrc_asp.solver.team_cpsat.team_lower_bound`: a best response is a team assembly too).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from numbers import Integral
from typing import Any

import numpy as np

from hrc_asp.errors import ConfigurationError
from hrc_asp.humans.adaptive import AdaptiveHuman
from hrc_asp.humans.base import HumanModel
from hrc_asp.humans.boltzmann import BoltzmannFatiguedHuman, BoltzmannHuman
from hrc_asp.humans.builtin import FatiguedHuman, PreferenceHuman
from hrc_asp.humans.registry import make_human
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import TeamAssembly
from hrc_asp.problem.io import load_problem
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.solver.limits import check_task_count
from hrc_asp.solver.response_search import (
    INF,
    Episode,
    Plan,
    ResponseSearch,
    Value,
    actions_of,
    add,
    observed,
    play_through,
    robot_step,
)
from hrc_asp.solver.team_cpsat import team_lower_bound
from hrc_asp.solver.team_search import TeamForker, renewed_attributes

#: The choice rules that read only the state of the dominance key (never the clock).
_KEYED_CHOICES = frozenset({PreferenceHuman.choose, FatiguedHuman.choose, AdaptiveHuman.choose,
                            BoltzmannHuman.choose, BoltzmannFatiguedHuman.choose})


class StochasticHumanError(ConfigurationError):
    """A human model drew from its random generator in a search without ``samples``."""


@dataclass(frozen=True)
class BestResponse:
    """The robot's best policy found beside a fixed human, and what the search proved.

    ``makespan`` is the mean over the episodes (one beside a deterministic human, whose
    ``samples`` is ``None``; else ``samples`` of them), ``unwanted`` the number of them the
    human judged unwanted, ``makespans`` each one's. ``actions`` holds, per episode, the
    robot's actions as ``RobotAssist-v0`` steps take them (reset with ``seed``, or with
    ``sample_seeds[k]`` for sample ``k``). ``schedule`` is the first episode's. The bound is
    lexicographic: no robot policy has fewer unwanted than ``unwanted_lower_bound``, nor as
    many with a mean makespan below ``lower_bound`` (both equal the answer's when
    ``optimal``).
    """

    makespan: float
    unwanted: int
    samples: int | None
    optimal: bool
    lower_bound: float
    unwanted_lower_bound: int
    nodes: int
    wall_time_s: float
    human_model: str
    seed: int
    peak_fatigue: float
    makespans: list[float] = field(repr=False)
    schedule: dict[str, list[list[float]]] = field(repr=False)
    actions: list[list[int]] = field(repr=False)
    sample_seeds: list[int] | None = field(default=None, repr=False)

    def to_dict(self) -> dict[str, object]:
        """The answer as a JSON-ready dict (actions as task indices, WAIT = the task count)."""
        return {"makespan": self.makespan, "unwanted": self.unwanted, "samples": self.samples,
                "optimal": self.optimal, "lower_bound": self.lower_bound,
                "unwanted_lower_bound": self.unwanted_lower_bound, "nodes": self.nodes,
                "wall_time_s": self.wall_time_s, "human_model": self.human_model,
                "seed": self.seed, "peak_fatigue": self.peak_fatigue,
                "makespans": self.makespans, "schedule": self.schedule,
                "actions": self.actions, "sample_seeds": self.sample_seeds}


#: Above this many tasks, an unproven best response beside a deterministic human also takes
#: the team optimum's CP-SAT bound (:func:`~hrc_asp.solver.team_cpsat.team_lower_bound`), with
#: this share of the time limit.
TEAM_BOUND_TASKS = 12
TEAM_BOUND_SHARE = 0.2


def solve_best_response(problem: AssemblyProblem | str,
                        human_model: str | type[HumanModel] | None = None,
                        human_options: dict[str, Any] | None = None, *,
                        rules: TeamRules | None = None, time_limit: float = 60.0, seed: int = 0,
                        samples: int | None = None) -> BestResponse:
    """The robot's best decisions beside a fixed simulated human, by branch-and-bound.

    :param problem: a problem or a problem name/path, with its ``[robot]`` data.
    :param human_model: the human model (default: the problem's ``[human] model``).
    :param human_options: the human model's parameters.
    :param rules: the team dynamics' rules (default :class:`~hrc_asp.mdp.rules.TeamRules`);
        task times are deterministic whatever their ``stochastic``.
    :param time_limit: seconds of search; past it the best policy found is returned with
        ``optimal=False`` and a proven bound.
    :param seed: the generator's seed (beside a deterministic human), or the seed the
        samples' seeds are drawn from.
    :param samples: beside a stochastic human, the number of sampled episodes (required);
        the robot's policy is then the best non-anticipative one for that sample.

    See the module docstring for the search, what it proves and how a stochastic human is
    told apart.
    """
    if isinstance(problem, str):
        problem = load_problem(problem)
    check_task_count(problem)
    if samples is not None and (isinstance(samples, bool) or not isinstance(samples, Integral)
                                or samples < 1):
        raise ConfigurationError(f"samples must be a whole number >= 1, got {samples!r}")
    started_at = time.perf_counter()
    human = make_human(human_model, problem, **(human_options or {}))
    name = human.name or type(human).__name__
    rules = TeamRules() if rules is None else rules
    base = TeamAssembly(problem, human, rules.deterministic())
    if samples is None:
        seeds = None
        rng = np.random.default_rng(seed)
        renewed = renewed_attributes(base, rng)  # resets base with rng, which every copy shares
        roots = [base]
        memo = human.pruning.dominance and type(human).choose in _KEYED_CHOICES
    else:
        seeds = [int(s) for s in np.random.SeedSequence(seed).generate_state(samples)]
        renewed = renewed_attributes(base, np.random.default_rng(seed))
        roots = []
        memo = False
    fork = TeamForker(base, renewed, own_rng=samples is not None)
    for sample_seed in seeds or []:
        team = fork(base)  # its own generator, which its copies copy
        team.reset(np.random.default_rng(sample_seed))
        roots.append(team)
    # Beyond the exact search's reach a share of the limit goes to the team's CP-SAT bound.
    team_bound = samples is None and problem.n_tasks > TEAM_BOUND_TASKS
    search_limit = time_limit * (1.0 - TEAM_BOUND_SHARE) if team_bound else time_limit
    search = ResponseSearch(problem, human, fork, started_at + search_limit, memo)
    if samples is None:
        fresh = np.random.default_rng(seed).bit_generator.state

        def watch() -> None:
            if rng.bit_generator.state != fresh:
                raise StochasticHumanError(
                    f"human model {name!r} draws from its random generator (a stochastic "
                    "human): its best response is over sampled episodes; pass samples=K "
                    "(--samples K on the command line)")
        search.watch = watch
    episodes = []
    for k, team in enumerate(roots):
        play_through(team)
        search.watch()
        episodes.append(search.judged(Episode(team, k, False, -1), 0))
    roots = episodes
    finished = [e for e in roots if e.team.finished]
    parts: dict[tuple, list[Episode]] = {}
    for episode in roots:
        if not episode.team.finished:
            parts.setdefault(observed(episode.team), []).append(episode)
    plans: list[tuple[frozenset[int], Plan]] = []
    low: Value = (0, 0.0)
    for episode in finished:
        low = add(low, search.lower(episode))
    for part in parts.values():
        first = min((search.rollout(part, score) for score in
                     (search._by_critical_path, search._by_load, search._by_bound)),
                    key=lambda r: r[0])
        _, plan, part_low = search.solve(part, INF, incumbent=first)
        search.watch()
        plans.append((frozenset(e.sample for e in part), plan))
        low = add(low, part_low)
    # The answer, replayed from the plans (each sample's episode from its own generator).
    actions, makespans, unwanted, peak, schedule = [], [], 0, 0.0, None
    for k, rng in enumerate(seeds if seeds is not None else [seed]):
        plan = next((sub for members, sub in plans if k in members), None)
        moves = actions_of(plan, k)
        team = fork(base)
        team.reset(np.random.default_rng(rng))
        play_through(team)
        for action in moves:
            robot_step(team, action)
        actions.append(moves)
        makespans.append(team.clock)
        unwanted += bool(team.unwanted)
        peak = max(peak, float(team.peak_fatigue))
        if schedule is None:
            schedule = {agent: [[tid, start, end] for tid, start, end in works]
                        for agent, works in team.schedule().items()}
    count = len(makespans)
    mean = float(sum(makespans) / count)
    optimal = not search.timed_out
    if optimal:
        bound_unwanted, bound = unwanted, mean
    else:
        bound_unwanted = min(int(low[0]), unwanted)
        bound = min(float(low[1] / count), mean) if bound_unwanted == unwanted else \
            float(low[1] / count)
        if team_bound and unwanted == 0:  # a better policy is wanted too: the team bound holds
            left = max(1.0, started_at + time_limit - time.perf_counter())
            bound = min(mean, max(bound, team_lower_bound(problem, human, rules,
                                                          time_limit=left)))
    return BestResponse(mean, unwanted, None if samples is None else int(samples), optimal,
                        bound, bound_unwanted, search.nodes,
                        time.perf_counter() - started_at, name, seed, peak, makespans,
                        schedule or {}, actions, seeds)
