"""The exact team optimum: the best robot-and-human schedule under :class:`TeamAssembly`'s rules.

:func:`solve_team` searches the team's joint decisions depth first, exactly as
:class:`~hrc_asp.mdp.team.TeamAssembly` simulates them under the given
:class:`~hrc_asp.mdp.rules.TeamRules` with deterministic times: each node is
a copy of a ``TeamAssembly`` (its episode state and its human model's state), each edge one
call of :meth:`~hrc_asp.mdp.team.TeamAssembly.step` with a joint action both agents' action
masks allow. The dynamics (eq. 18 times, the human model's durations, fatigue and rests, the
conflict rule, the human's verdict) are never re-derived: only the lower bound below and the
early pruning of assemblies already judged unwanted read the problem's data.

The objective is the smallest makespan (eq. 17's team counterpart, the clock when the last
task finishes) among the assemblies the human model judges wanted; unwanted ones are not
solutions.

The lower bound is :class:`~hrc_asp.solver.team_search.TeamBound` (see
:mod:`hrc_asp.solver.team_search`, shared with the best response).

Pruning and the memo are used only where the human model declares them safe
(:attr:`HumanModel.pruning <hrc_asp.humans.base.HumanModel.pruning>`, a
:class:`~hrc_asp.humans.base.Pruning`):

- ``dominance``: its verdict is the preference rules on the start order, so a node whose
  start order already breaks a rule (checked incrementally by the problem's preference
  constraints) has only unwanted completions and is cut; with ``fatigue_verdict`` also a
  node whose peak fatigue already passed ``fatigue_limit``. Its state is the fatigue alone
  and its dynamics do not depend on the clock, so the future of a node depends only on
  (done set, running works with their remaining times, both setups held, last task
  started, fatigue); of two nodes with that key, one reached no later and with no higher
  peak fatigue does at least as well: the other is cut.

Without ``dominance`` every node is expanded and judged only when the assembly finishes.

Beyond the exact search's reach (``method="auto"`` past :data:`EXACT_TASKS` tasks, or
``"cpsat"``) the bound comes from a CP-SAT relaxation of the same dynamics and the assembly
from its schedules replayed through them (:mod:`hrc_asp.solver.team_cpsat`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hrc_asp.errors import ConfigurationError
from hrc_asp.humans.base import HumanModel
from hrc_asp.humans.registry import make_human
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import HUMAN, ROBOT, TeamAssembly
from hrc_asp.problem.io import load_problem
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.solver.limits import check_task_count
from hrc_asp.solver.team_cpsat import schedule_team
from hrc_asp.solver.team_replay import Replay
from hrc_asp.solver.team_search import TeamBound, TeamForker, dominance_key, renewed_attributes


@dataclass(frozen=True)
class TeamSolution:
    """The best wanted team schedule found, and what the search proved about it.

    ``makespan``, ``schedule``, ``actions`` and ``peak_fatigue`` are ``None`` when no wanted
    assembly was found (``optimal`` then says whether none exists). ``lower_bound`` is a
    proven lower bound of the best wanted makespan (equal to ``makespan`` when ``optimal``;
    ``inf`` when the search proved that no wanted assembly exists). ``actions`` are the joint
    actions, one ``{"robot": a, "human": b}`` per :meth:`TeamAssembly.step`, that replay it.
    """

    makespan: float | None
    schedule: dict[str, list[list[float]]] | None
    optimal: bool
    lower_bound: float
    unwanted: bool | None
    peak_fatigue: float | None
    nodes: int
    wall_time_s: float
    human_model: str
    actions: list[dict[str, int]] | None = field(default=None, repr=False)

    def to_dict(self) -> dict[str, object]:
        """The answer as a JSON-ready dict, ``actions`` as :meth:`TeamAssembly.step` takes them
        (``hrc-asp solve --team --json`` gives them as task ids, with a ``status``)."""
        return {"makespan": self.makespan, "schedule": self.schedule, "optimal": self.optimal,
                "lower_bound": None if math.isinf(self.lower_bound) else self.lower_bound,
                "unwanted": self.unwanted, "peak_fatigue": self.peak_fatigue,
                "nodes": self.nodes, "wall_time_s": self.wall_time_s,
                "human_model": self.human_model, "actions": self.actions}


def _joint_actions(team: TeamAssembly) -> list[tuple[int, int]]:
    """The joint actions ``(robot, human)`` both masks allow, one per distinct successor.

    When both pick the same task the human gets it. Under the ``"wait"`` conflict rule the
    robot then waits, the same step as the robot's WAIT; under ``"redecide"`` it decides again
    among its other tasks and WAIT (valid now that the human works), which the pairs of the
    human's task with the robot's other actions reach directly. Either way the pair is
    redundant where WAIT is valid for the robot, and kept only where it is not (there it is
    the only way the robot waits).
    """
    n, wait = team.n_tasks, team.wait
    robot_bits, human_bits = team.mask_bits(ROBOT), team.mask_bits(HUMAN)
    robot = [a for a in range(n + 1) if robot_bits >> a & 1]
    human = [a for a in range(n + 1) if human_bits >> a & 1]
    robot_waits = bool(robot_bits >> wait & 1)
    pairs = []
    for h in human:
        for r in robot:
            if r == h != wait and robot_waits:
                continue
            # Both may WAIT with nothing running only under the fatigue constraint: a rest.
            pairs.append((r, h))
    return pairs


#: The methods of :func:`solve_team`.
TEAM_METHODS = ("auto", "bnb", "cpsat")
#: ``method="auto"``: up to this many tasks the exact search alone, as ``"bnb"``.
EXACT_TASKS = 12
#: ``method="auto"`` beyond :data:`EXACT_TASKS`: the seconds of the exact search first (or
#: this share of the limit, if more, or :data:`EXACT_FIRST_SHARE_SMALL` up to
#: :data:`SMALL_TASKS` tasks, where it often proves in time); where it does not prove its
#: answer in them, CP-SAT and replays take the rest.
EXACT_FIRST_S = 2.0
EXACT_FIRST_SHARE = 0.25
EXACT_FIRST_SHARE_SMALL = 0.5
SMALL_TASKS = 16


def solve_team(problem: AssemblyProblem | str, human_model: str | type[HumanModel] | None = None,
               human_options: dict[str, Any] | None = None, *, rules: TeamRules | None = None,
               time_limit: float = 60.0, seed: int = 0, method: str = "auto") -> TeamSolution:
    """The minimum makespan of a wanted team assembly, and a proven lower bound.

    :param problem: a problem or a problem name/path, with its ``[robot]`` data.
    :param human_model: the human model (default: the problem's ``[human] model``).
    :param human_options: the human model's parameters.
    :param rules: the team dynamics' rules (default :class:`~hrc_asp.mdp.rules.TeamRules`);
        the search takes deterministic (expected) task times whatever their ``stochastic``.
    :param time_limit: seconds of search; past it the best assembly found is returned with
        ``optimal=False`` and the proven ``lower_bound``.
    :param seed: seeds the generator the human model is reset with (a randomized human draws
        its parameters from it; times are deterministic).
    :param method: ``"bnb"``: the exact branch-and-bound over joint actions of the module
        docstring; ``"cpsat"``: the CP-SAT relaxation's bound with its schedules replayed in
        the dynamics and improved by a local search (:mod:`hrc_asp.solver.team_cpsat`);
        ``"auto"`` (default): ``"bnb"`` up to :data:`EXACT_TASKS` tasks; beyond, the exact
        search for a share of the limit (:data:`EXACT_FIRST_SHARE`), its answer where it
        proves it, else
        ``"cpsat"`` for the rest of the limit, with the better assembly and the higher bound
        of the two. Beyond the exact search the limit is wall-clock time: the answer then
        depends on the machine's speed and load.

    See the module docstring for the search, the bound and why it is sound.
    """
    if method not in TEAM_METHODS:
        raise ConfigurationError(f"method must be one of {', '.join(TEAM_METHODS)}, got "
                                 f"{method!r}")
    if isinstance(problem, str):
        problem = load_problem(problem)
    check_task_count(problem)
    started_at = time.perf_counter()
    rules = TeamRules() if rules is None else rules
    exact = None
    if method == "auto" and problem.n_tasks <= EXACT_TASKS:
        method = "bnb"
    if method != "cpsat":
        share = EXACT_FIRST_SHARE_SMALL if problem.n_tasks <= SMALL_TASKS else EXACT_FIRST_SHARE
        first = time_limit if method == "bnb" else min(time_limit,
                                                       max(EXACT_FIRST_S, share * time_limit))
        exact = _branch_and_bound(problem, human_model, human_options, rules, first, seed,
                                  started_at)
        if method == "bnb" or exact.optimal:
            return exact
    human = make_human(human_model, problem, **(human_options or {}))
    left = time_limit - (time.perf_counter() - started_at)
    incumbent = None
    if exact is not None and exact.makespan is not None:
        incumbent = Replay(exact.makespan, False, float(exact.peak_fatigue), exact.actions,
                           exact.schedule, 0.0)
    found = schedule_team(problem, human, rules, time_limit=max(0.0, left), seed=seed,
                          incumbent=incumbent)
    lower = max(found.lower_bound, exact.lower_bound if exact is not None else 0.0)
    nodes = exact.nodes if exact is not None else 0
    wall = time.perf_counter() - started_at
    name = human.name or type(human).__name__
    best = found.replay
    if best is None:
        return TeamSolution(None, None, False, lower, None, None, nodes, wall, name)
    lower = min(lower, best.makespan)
    return TeamSolution(best.makespan, best.schedule, lower >= best.makespan - 1e-9, lower,
                        best.unwanted, best.peak_fatigue, nodes, wall, name,
                        [dict(joint) for joint in best.actions])


def _branch_and_bound(problem: AssemblyProblem, human_model: str | type[HumanModel] | None,
                      human_options: dict[str, Any] | None, rules: TeamRules,
                      time_limit: float, seed: int, started_at: float) -> TeamSolution:
    """:func:`solve_team`'s exact search (the module docstring), ``time_limit`` seconds from
    ``started_at``."""
    human = make_human(human_model, problem, **(human_options or {}))
    team = TeamAssembly(problem, human, rules.deterministic())
    fork = TeamForker(team, renewed_attributes(team, np.random.default_rng(seed)))
    pruning = human.pruning
    safe = pruning.dominance
    bound = TeamBound(problem, human_exact=pruning.never_quicker)
    preferences = problem.constraints
    limit = float(human.fatigue_limit) \
        if safe and pruning.fatigue_verdict and human.fatigue_limit is not None else math.inf
    memo: dict[tuple, list[tuple[float, float]]] = {}

    best: TeamAssembly | None = None
    best_path: tuple | None = None
    best_time = math.inf
    # Stack entries: (lower bound, node, path of joint actions, last task started).
    root_low = bound(team)
    stack: list[tuple[float, TeamAssembly, tuple | None, int]] = [(root_low, team, None, -1)]
    nodes = pops = 0
    timed_out = False
    while stack:
        pops += 1
        if pops % 64 == 1 and time.perf_counter() - started_at > time_limit:
            timed_out = True
            break
        low, node, path, last = stack.pop()
        if low >= best_time - 1e-9 * max(1.0, abs(best_time)):
            continue
        if safe:
            key = dominance_key(node, last)
            seen = memo.setdefault(key, [])
            if any(c <= node.clock and p <= node.peak_fatigue for c, p in seen):
                continue
            seen.append((node.clock, node.peak_fatigue))
        nodes += 1
        children = []
        for r, h in _joint_actions(node):
            child = fork(node)
            before = len(child.works)
            child.step({ROBOT: r, HUMAN: h})
            child_last = last
            if safe:
                started = node.done_mask | node.busy_mask
                broken = False
                for work in child.works[before:]:
                    broken = broken or preferences.breaks(work.action, started, child_last)
                    started |= 1 << work.action
                    child_last = work.action
                if broken or child.peak_fatigue > limit:
                    continue
            else:
                for work in child.works[before:]:
                    child_last = work.action
            step_path = (path, (r, h))
            if child.finished:
                if not child.unwanted and child.clock < best_time:
                    best, best_path, best_time = child, step_path, child.clock
                continue
            child_low = bound(child)
            if child_low < best_time:
                children.append((child_low, child, step_path, child_last))
        children.sort(key=lambda entry: -entry[0])  # the lowest bound is popped first
        stack.extend(children)

    if timed_out:
        pending = min([entry[0] for entry in stack], default=math.inf)
        lower = max(root_low, min(best_time, pending))
    else:
        lower = best_time
    wall = time.perf_counter() - started_at
    name = human.name or type(human).__name__
    if best is None:
        return TeamSolution(None, None, not timed_out, lower, None, None, nodes, wall, name)
    actions: list[dict[str, int]] = []
    while best_path is not None:
        best_path, (r, h) = best_path
        actions.append({ROBOT: r, HUMAN: h})
    actions.reverse()
    schedule = {agent: [[tid, start, end] for tid, start, end in works]
                for agent, works in best.schedule().items()}
    return TeamSolution(best.clock, schedule, not timed_out, lower, bool(best.unwanted),
                        float(best.peak_fatigue), nodes, wall, name, actions)
