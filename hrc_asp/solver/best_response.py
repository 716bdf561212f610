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
many with a mean makespan below ``lower_bound``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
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
from hrc_asp.mdp.team import HUMAN, ROBOT, TeamAssembly
from hrc_asp.problem.io import load_problem
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.solver.limits import check_task_count
from hrc_asp.solver.team_search import TeamBound, TeamForker, dominance_key, renewed_attributes

#: The choice rules that read only the state of the dominance key (never the clock).
_KEYED_CHOICES = frozenset({PreferenceHuman.choose, FatiguedHuman.choose, AdaptiveHuman.choose,
                            BoltzmannHuman.choose, BoltzmannFatiguedHuman.choose})
#: Expansions between two looks at the clock and the generator.
_CHECK_EVERY = 64



class StochasticHumanError(ConfigurationError):
    """A human model drew from its random generator in a search without ``samples``."""


Value = tuple[int, float]  # (unwanted episodes, summed makespan), compared lexicographically
_INF: Value = (1 << 62, math.inf)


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


def robot_step(team: TeamAssembly, action: int) -> None:
    """One ``RobotAssist-v0`` step: the robot's ``action``, the human's model answering it,
    then the team steps in which the robot can only WAIT, played through."""
    team.step({ROBOT: action, HUMAN: team.simulated_human_action(action)})
    play_through(team)


def play_through(team: TeamAssembly) -> None:
    """Step ``team`` while the robot can only WAIT (as ``RobotAssist-v0`` does)."""
    wait = team.wait
    while not team.finished and not team.task_mask(ROBOT):
        team.step({ROBOT: wait, HUMAN: team.simulated_human_action(wait)})


def observed(team: TeamAssembly) -> tuple:
    """What the robot has observed of an episode: every start (agent, task, start and end
    time), the done set, the clock and the human's fatigue."""
    return (tuple(team.works), team.done_mask, team.clock, team.human.fatigue)


class _Episode:
    """One sample's episode at a node: its team, whether the verdict is already known to be
    unwanted (``doomed``, only where the model promises how it judges) and its last start."""

    __slots__ = ("doomed", "last", "sample", "team")

    def __init__(self, team: TeamAssembly, sample: int, doomed: bool, last: int) -> None:
        self.team, self.sample, self.doomed, self.last = team, sample, doomed, last


def _less(a: Value, b: Value) -> bool:
    """``a < b`` lexicographically, the makespans with a relative tolerance."""
    if a[0] != b[0]:
        return a[0] < b[0]
    return a[1] < b[1] - 1e-9 * max(1.0, abs(b[1]))


def _add(a: Value, b: Value) -> Value:
    return (a[0] + b[0], a[1] + b[1])


def _sub(a: Value, b: Value) -> Value:
    return (a[0] - b[0], a[1] - b[1])


def _least(a: Value, b: Value) -> Value:
    return b if _less(b, a) else a


Plan = tuple[int, tuple[tuple[frozenset[int], Any], ...]]  # action, (samples, their plan)


class _ResponseBound(TeamBound):
    """:class:`TeamBound`, and the two agents' work split at best: the least ``T`` with both
    agents' remaining work (their running works' rest, then each unstarted task at its
    least time for the agent that takes it, the ones the robot cannot do the human's) within
    ``T - clock``, tasks split fractionally (the linear relaxation of two unrelated machines:
    the tasks go to the human in order of its time over the robot's until the loads meet)."""

    def __init__(self, problem: AssemblyProblem, human_exact: bool) -> None:
        super().__init__(problem, human_exact)
        self._orders: dict[int, list[tuple[int, float, float]]] = {}

    def split_order(self, done: int) -> list[tuple[int, float, float]]:
        """Per task from done set ``done``: ``(task, human's least, robot's least)``, the ones
        the robot cannot do first, then by the human's time over the robot's."""
        found = self._orders.get(done)
        if found is None:
            _, human = self.least(done)
            robot = []
            for a in range(self.n):
                corr = self.neg[a] + sum(p for k, p in enumerate(self.pos[a]) if done >> k & 1)
                robot.append(max(0.0, self.base_r[a] + corr))
            found = sorted(((a, human[a], robot[a]) for a in range(self.n)),
                           key=lambda t: -1.0 if math.isinf(t[2]) else
                           (t[1] / t[2] if t[2] > 0 else math.inf))
            self._orders[done] = found
        return found

    def __call__(self, team: TeamAssembly) -> float:
        bound = super().__call__(team)
        if team.finished:
            return bound
        clock = team.clock
        unstarted = self.full & ~team.done_mask & ~team.busy_mask
        human = robot = 0.0
        for agent, work in team.running.items():
            if agent == HUMAN:
                human += work.end - clock
            else:
                robot += work.end - clock
        movable = []
        for a, h, r in self.split_order(team.done_mask):
            if unstarted >> a & 1:
                if math.isinf(r):
                    human += h
                else:
                    robot += r
                    movable.append((h, r))
        for h, r in movable:  # to the human, while that lowers the larger load
            if human + h <= robot - r:
                human, robot = human + h, robot - r
            else:
                if human < robot:
                    share = (robot - human) / (h + r)
                    human, robot = human + share * h, robot - share * r
                break
        return max(bound, clock + max(human, robot))


class _Search:
    """The AND-OR branch-and-bound of the module docstring over groups of episodes."""

    def __init__(self, problem: AssemblyProblem, human: HumanModel, fork: TeamForker,
                 deadline: float, memo: bool) -> None:
        pruning = human.pruning
        self.fork = fork
        self.bound = _ResponseBound(problem, human_exact=pruning.never_quicker)
        self.verdict = pruning.dominance
        self.limit = float(human.fatigue_limit) if pruning.dominance and \
            pruning.fatigue_verdict and human.fatigue_limit is not None else math.inf
        self.preferences = problem.constraints
        self.deadline = deadline
        self.memo: dict[tuple, list[tuple[float, float, bool]]] | None = {} if memo else None
        self.tails = _tails(problem)
        #: Per task: the human's fatigue work in it (load times base time), the robot's
        #: rollout that relieves the human taking the largest first.
        self.loads = [float(t.ergonomic_load) * float(b)
                      for t, b in zip(problem.tasks, problem.base_times, strict=True)]
        self.nodes = 0
        self.timed_out = False
        self.watch: Callable[[], None] = lambda: None

    # ------------------------------------------------------------------ episodes
    def step(self, episode: _Episode, action: int) -> _Episode:
        """The episode after the robot's ``action`` (a new copy)."""
        team = self.fork(episode.team)
        before = len(team.works)
        robot_step(team, action)
        return self.judged(_Episode(team, episode.sample, episode.doomed, episode.last), before)

    def judged(self, episode: _Episode, before: int) -> _Episode:
        """``episode`` with its starts from ``works[before]`` on read: its last start and,
        where the model promises how it judges, whether it is already unwanted."""
        team = episode.team
        works = team.works
        if self.verdict:
            started = 0
            for work in works[:before]:
                started |= 1 << work.action
            for work in works[before:]:
                episode.doomed = episode.doomed or self.preferences.breaks(
                    work.action, started, episode.last)
                started |= 1 << work.action
                episode.last = work.action
            episode.doomed = episode.doomed or team.peak_fatigue > self.limit
        elif len(works) > before:
            episode.last = works[-1].action
        return episode

    def lower(self, episode: _Episode) -> Value:
        """A lower bound of the episode's value under any robot policy (exact when done)."""
        team = episode.team
        if team.finished:
            return (int(team.unwanted), team.clock)
        return (int(episode.doomed), self.bound(team))

    def successors(self, group: list[_Episode], action: int,
                   ) -> tuple[Value, list[list[_Episode]], list[Value]]:
        """The robot's ``action`` in every episode of ``group``: the finished ones' summed
        value, the unfinished ones split by what the robot observes, each part's bound."""
        finished: Value = (0, 0.0)
        parts: dict[tuple, list[_Episode]] = {}
        for episode in group:
            child = self.step(episode, action)
            if child.team.finished:
                finished = _add(finished, self.lower(child))
            else:
                parts.setdefault(observed(child.team) if len(group) > 1 else (), []).append(child)
        groups = list(parts.values())
        lows = [self.group_lower(g) for g in groups]
        return finished, groups, lows

    def group_lower(self, group: list[_Episode]) -> Value:
        total: Value = (0, 0.0)
        for episode in group:
            total = _add(total, self.lower(episode))
        return total

    # ------------------------------------------------------------------ the search
    def solve(self, group: list[_Episode], upper: Value,
              incumbent: tuple[Value, Plan] | None = None,
              ) -> tuple[Value | None, Plan | None, Value]:
        """``(value, plan, low)`` of ``group``: ``low`` a lower bound of its best value; the
        best value and its plan where it is below ``upper`` (``None, None`` where ``low``
        proves it is not); past the deadline, the best plan found (a rollout where none)."""
        self.nodes += 1
        if self.nodes % _CHECK_EVERY == 1:
            self.watch()
            if time.perf_counter() > self.deadline:
                self.timed_out = True
        if self.timed_out:
            value, plan = self.rollout(group, self._by_bound)
            return value, plan, self.group_lower(group)
        if self.memo is not None:  # one episode: a node reached earlier may dominate it
            episode = group[0]
            team = episode.team
            seen = self.memo.setdefault(dominance_key(team, episode.last), [])
            if any(c <= team.clock and p <= team.peak_fatigue and d <= episode.doomed
                   for c, p, d in seen):
                return None, None, upper
            seen.append((team.clock, team.peak_fatigue, episode.doomed))
        options = []
        bits = group[0].team.mask_bits(ROBOT)
        for action in range(group[0].team.wait + 1):
            if bits >> action & 1:
                finished, groups, lows = self.successors(group, action)
                low = finished
                for part_low in lows:
                    low = _add(low, part_low)
                options.append((low, action, finished, groups, lows))
        options.sort(key=lambda option: option[0])
        best, best_plan = incumbent if incumbent is not None else (None, None)
        low_all = _INF
        for low, action, finished, groups, lows in options:
            threshold = upper if best is None else _least(upper, best)
            if self.timed_out or not _less(low, threshold):
                low_all = _least(low_all, low)
                if self.timed_out:
                    continue  # no more searching: the bound is all this option adds
                break  # the options are sorted: none of the rest is below the threshold
            value, plans, action_low = self._and(groups, lows, finished, threshold)
            low_all = _least(low_all, action_low)
            if value is not None and (best is None or _less(value, best)):
                best, best_plan = value, (action, plans)
        if best is None and self.timed_out:
            best, best_plan = self.rollout(group, self._by_bound)
        if best is not None and (self.timed_out or _less(best, upper)):
            return best, best_plan, _least(low_all, best)
        return None, None, low_all

    def _and(self, groups: list[list[_Episode]], lows: list[Value], finished: Value,
             threshold: Value) -> tuple[Value | None, tuple, Value]:
        """The parts of one action solved in turn while their sum can beat ``threshold``:
        their summed value and plans (``None`` when cut) and the action's lower bound."""
        total = low_sum = finished
        remaining: Value = (0, 0.0)  # the bounds of the parts not solved yet
        for part_low in lows:
            remaining = _add(remaining, part_low)
        plans = []
        for part, part_low in zip(groups, lows, strict=True):
            remaining = _sub(remaining, part_low)
            upper = _INF if self.timed_out else _sub(_sub(threshold, total), remaining)
            value, plan, low = self.solve(part, upper)
            low_sum = _add(low_sum, low)
            if value is None:
                return None, (), _add(low_sum, remaining)
            total = _add(total, value)
            plans.append((frozenset(e.sample for e in part), plan))
        return total, tuple(plans), low_sum

    # ------------------------------------------------------------------ rollouts
    def _by_bound(self, group: list[_Episode], action: int) -> Value:
        finished, _, lows = self.successors(group, action)
        for part_low in lows:
            finished = _add(finished, part_low)
        return finished

    def _by_critical_path(self, group: list[_Episode], action: int) -> Value:
        return (0, -self.tails[action] if action < len(self.tails) else math.inf)

    def _by_load(self, group: list[_Episode], action: int) -> Value:
        return (0, -self.loads[action] if action < len(self.loads) else math.inf)

    def rollout(self, group: list[_Episode], score: Callable[[list[_Episode], int], Value],
                ) -> tuple[Value, Plan]:
        """A complete plan for ``group``: at every decision the action of the least
        ``score``, then each part on its own; its value."""
        bits = group[0].team.mask_bits(ROBOT)
        actions = [a for a in range(group[0].team.wait + 1) if bits >> a & 1]
        action = min(actions, key=lambda a: score(group, a))
        finished, groups, _ = self.successors(group, action)
        total, plans = finished, []
        for part in groups:
            value, plan = self.rollout(part, score)
            total = _add(total, value)
            plans.append((frozenset(e.sample for e in part), plan))
        return total, (action, tuple(plans))


def _tails(problem: AssemblyProblem) -> list[float]:
    """Per task: the longest chain of base times from it to the end (the greedy robot's
    critical path first)."""
    masks = problem.prerequisite_masks
    n = problem.n_tasks
    tail = [0.0] * n
    for _ in range(n):
        for a in range(n):
            after = [tail[b] for b in range(n) if masks[b] >> a & 1]
            tail[a] = float(problem.base_times[a]) + max(after, default=0.0)
    return tail


def _actions_of(plan: Plan | None, sample: int) -> list[int]:
    """Sample ``sample``'s robot actions along ``plan``."""
    actions = []
    while plan is not None:
        action, parts = plan
        actions.append(action)
        plan = next((sub for members, sub in parts if sample in members), None)
    return actions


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
    search = _Search(problem, human, fork, started_at + time_limit, memo)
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
        episodes.append(search.judged(_Episode(team, k, False, -1), 0))
    roots = episodes
    finished = [e for e in roots if e.team.finished]
    parts: dict[tuple, list[_Episode]] = {}
    for episode in roots:
        if not episode.team.finished:
            parts.setdefault(observed(episode.team), []).append(episode)
    plans: list[tuple[frozenset[int], Plan]] = []
    low: Value = (0, 0.0)
    for episode in finished:
        low = _add(low, search.lower(episode))
    for part in parts.values():
        first = min((search.rollout(part, score) for score in
                     (search._by_critical_path, search._by_load, search._by_bound)),
                    key=lambda r: r[0])
        _, plan, part_low = search.solve(part, _INF, incumbent=first)
        search.watch()
        plans.append((frozenset(e.sample for e in part), plan))
        low = _add(low, part_low)
    # The answer, replayed from the plans (each sample's episode from its own generator).
    actions, makespans, unwanted, peak, schedule = [], [], 0, 0.0, None
    for k, rng in enumerate(seeds if seeds is not None else [seed]):
        plan = next((sub for members, sub in plans if k in members), None)
        moves = _actions_of(plan, k)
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
    return BestResponse(mean, unwanted, None if samples is None else int(samples), optimal,
                        bound, bound_unwanted, search.nodes,
                        time.perf_counter() - started_at, name, seed, peak, makespans,
                        schedule or {}, actions, seeds)
