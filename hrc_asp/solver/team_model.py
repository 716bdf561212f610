"""The team schedule as a CP-SAT model: a relaxation of :class:`~hrc_asp.mdp.team.TeamAssembly`
whose optimum is a proven lower bound of the best wanted team makespan.

Variables (times in integer units of ``1 / TIME_SCALE`` t.u., fatigue in units of
``1 / FATIGUE_SCALE``):

- per task a start, a duration and an end (one interval), and one optional interval per agent
  that can do it (the robot's only where its ``[robot]`` data allow), exactly one present;
  ``NoOverlap`` per agent, a ``Cumulative`` of capacity 2 over all (redundant), precedence
  ``end(u) <= start(v)``, the "before" preference rules as ``start(then) <= start(first)``;
- per agent a circuit (``AddCircuit``) through a depot and the tasks it does (a task it does
  not do takes its self-loop): an arc ``u -> v`` says that ``v`` is the agent's next task after
  ``u``, so ``v`` pays the agent's setup time from ``u``'s setup (eq. 18's change times, the
  robot's own tool change time), and from the depot the setup from nothing held;
- per correction pair ``C[k, i]`` whose order precedence leaves free, a literal "``k`` is
  finished when ``i`` starts", implying ``end(k) <= start(i)`` and its negation
  ``start(i) <= end(k)``;
- the duration is at least eq. 18 of the agent doing it: its base time, the corrections of the
  tasks finished at its start and its setup time; where eq. 18's terms are whole integer
  units, the robot's is at most one unit more, the human's at most its model's largest
  stretch of it (:class:`~hrc_asp.humans.builtin.FatiguedHuman` slows by at most ``1 +
  slowdown * fatigue_limit`` in a wanted assembly);
- each agent's least work fits in the makespan (redundant, for the linear relaxation);
- the dynamics never stall, and the human may do every task: whenever nothing is in progress
  the human starts a task (:meth:`TeamModel._human_always_starts`), so it starts at 0, the
  robot starts only while the human works (or as it starts), and the human waits only through
  one robot task that began before the wait (not under the fatigue constraint, where the team
  may stand still while the human rests).

For a fatigued human (:class:`~hrc_asp.humans.builtin.FatiguedHuman`, its equations unchanged)
the human's fatigue ``F`` is bounded from below along the human's circuit, with the verdict's
limit ``F <= fatigue_limit`` at every task's end (a wanted assembly never passes it):

- a task of load ``l`` and time ``d >= m`` (``m``: its least eq. 18 time) ends at ``F_end >=
  1 - (1 - F_start) exp(-lambda l m)``, plus at least the work law's least slope, at the
  longest time, over ``d - m``;
- over the idle time ``g`` before the next task, ``F_start >= F_end exp(-mu g)``, bounded by
  the tangents of the exponential at :data:`RECOVERY_TANGENTS`, with the product ``F_end g``
  an exact integer product;
- the slowed duration ``nominal (1 + slowdown F_start)`` is at least ``nominal + slowdown m
  F_start``;
- summed over the assembly (:meth:`TeamModel._fatigue_budget`), the fatigue the human's work
  adds less what its rests take away stays within the limit.

Every constraint holds for every assembly the dynamics reach that the human judges wanted,
once its times are floored to the integer units (a floored schedule keeps every precedence,
non-overlap and order; each rounding is taken in the direction that keeps the constraint
valid): the model's optimum is a lower bound of the best wanted makespan. Task times are
assumed never negative (generated and built-in problems keep them >= 1 t.u.).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hrc_asp.humans.base import HumanModel
from hrc_asp.humans.builtin import FatiguedHuman
from hrc_asp.mdp.team import HUMAN, ROBOT
from hrc_asp.problem.graph import ancestor_masks
from hrc_asp.problem.model import AssemblyProblem

#: Integer time units per t.u. (0.01 t.u. resolution; problem times have at most 2 decimals).
TIME_SCALE = 100
#: Integer fatigue units per fatigue 1.
FATIGUE_SCALE = 10_000
#: The factor of the integer coefficients of the fatigue laws.
_COEFFICIENT_SCALE = 1_000
#: The idle times (as ``mu g``) at which the recovery cut touches ``exp(-mu g)``.
RECOVERY_TANGENTS = (0.0, 0.5, 1.0, 2.0)


def _floor(value: float, scale: int = TIME_SCALE) -> int:
    """``value`` in integer units, rounded down (the decimal's own value where it is one)."""
    return math.floor(value * scale + 1e-7)


@dataclass(frozen=True)
class FatigueLaw:
    """The fatigued human's rates and limit, as the model's fatigue cuts read them."""

    fatigue_rate: float
    recovery_rate: float
    slowdown: float
    limit: float


def fatigue_law(human: HumanModel) -> FatigueLaw | None:
    """The fatigue law of ``human`` where it is the fatigued model's own (its class keeps every
    fatigue and verdict method of :class:`FatiguedHuman`), else None (no fatigue cuts)."""
    if not isinstance(human, FatiguedHuman):
        return None
    pruning = type(human).pruning
    inherited = all(getattr(type(human), name) is getattr(FatiguedHuman, name)
                    for name in ("duration", "work", "rest", "judge", "reset"))
    if not (pruning.dominance and pruning.fatigue_verdict and inherited):
        return None
    options = human.options
    return FatigueLaw(float(options["fatigue_rate"]), float(options["recovery_rate"]),
                      float(options["slowdown"]), float(options["fatigue_limit"]))


class TeamData:
    """Per agent and task, eq. 18's terms in integer units, and what the model reads besides."""

    def __init__(self, problem: AssemblyProblem) -> None:
        n = self.n = problem.n_tasks
        self.problem = problem
        times = problem.times
        self.capable = {HUMAN: [True] * n, ROBOT: list(problem.robot_can_do)}
        self.base = {HUMAN: [_floor(b) for b in problem.base_times],
                     ROBOT: [_floor(b) for b in problem.robot_times]}
        others = [None] * (len(times.attributes) - 1)
        changes = {HUMAN: (float(problem.tool_change_time), *others),
                   ROBOT: (problem.robot_tool_change_time, *others)}
        #: ``setup[agent][s][i]``: the agent's setup time of task ``i`` with setup ``s`` held.
        self.setup = {agent: [[_floor(times.setup_cost(held, i, changes[agent]))
                               for i in range(n)] for held in times.setups]
                      for agent in (HUMAN, ROBOT)}
        self.setup_of = list(times.setup_of)
        self.corrections = [[_floor(float(problem.correction_matrix[k, i])) for i in range(n)]
                            for k in range(n)]
        self.ancestors = ancestor_masks(problem.prerequisite_masks)
        terms = [*problem.base_times, *problem.robot_times, *problem.correction_matrix.flat,
                 *times.setup_times.flat, problem.robot_tool_change_time]
        #: Whether every term of eq. 18 is a whole number of integer units (floors are exact).
        self.exact = all(abs(x * TIME_SCALE - round(x * TIME_SCALE)) < 1e-6 for x in terms)
        self.loads = list(problem.ergonomic_loads)
        # Per task: the corrections always counted (ancestors) and the least of the others.
        self.fixed_correction = [sum(self.corrections[k][i] for k in range(n)
                                     if self.ancestors[i] >> k & 1) for i in range(n)]
        self.least_free = [sum(min(0, self.corrections[k][i]) for k in range(n)
                               if self.free(k, i)) for i in range(n)]

    def free(self, k: int, i: int) -> bool:
        """Whether precedence leaves open if ``k`` is finished when ``i`` starts."""
        return k != i and not (self.ancestors[i] >> k & 1 or self.ancestors[k] >> i & 1)

    def most_time(self, i: int) -> int:
        """An upper bound of the human's eq. 18 time of ``i`` in integer units, whatever is
        done or held."""
        problem = self.problem
        column = problem.correction_matrix[:, i]
        most = (problem.base_times[i] + sum(max(0.0, float(c)) for c in column)
                + max(float(row[i]) for row in problem.times.setup_times))
        return math.ceil(most * TIME_SCALE) + 1

    def least_time(self, agent: str, i: int) -> int:
        """A lower bound of eq. 18 for ``agent`` doing ``i``, whatever is done or held."""
        setup = min(row[i] for row in self.setup[agent])
        return self.base[agent][i] + self.fixed_correction[i] + self.least_free[i] + setup


class TeamModel:
    """The CP-SAT relaxation of the module docstring, for one problem, human and horizon."""

    def __init__(self, problem: AssemblyProblem, cp_model: object, *, horizon: int,
                 never_quicker: bool, rules: bool, law: FatigueLaw | None,
                 human_always_starts: bool, human_stretch: float | None = None) -> None:
        data = self.data = TeamData(problem)
        n = data.n
        model = self.model = cp_model.CpModel()
        self.horizon = horizon
        agents = [HUMAN, ROBOT]
        least = {g: [max(0, data.least_time(g, i)) if never_quicker or g == ROBOT else 0
                     for i in range(n)] for g in agents}
        self.start = [model.NewIntVar(0, horizon, f"s{i}") for i in range(n)]
        self.end = [model.NewIntVar(0, horizon, f"e{i}") for i in range(n)]
        low = [min(least[g][i] for g in agents if data.capable[g][i]) for i in range(n)]
        self.duration = [model.NewIntVar(min(low[i], horizon), horizon, f"d{i}")
                         for i in range(n)]
        s, e, d = self.start, self.end, self.duration
        main = [model.NewIntervalVar(s[i], d[i], e[i], f"i{i}") for i in range(n)]
        self.does: dict[str, list] = {}
        for g in agents:
            self.does[g] = [model.NewBoolVar(f"{g}{i}") if data.capable[g][i] else 0
                            for i in range(n)]
        for i in range(n):
            model.Add(sum(self.does[g][i] for g in agents) == 1)
        for g in agents:
            model.AddNoOverlap([model.NewOptionalIntervalVar(s[i], d[i], e[i], self.does[g][i],
                                                             f"{g}i{i}")
                                for i in range(n) if data.capable[g][i]])
        model.AddCumulative(main, [1] * n, 2)
        for v in range(n):
            for u in range(n):
                if problem.prerequisite_masks[v] >> u & 1:
                    model.Add(e[u] <= s[v])
        if rules:  # "first before then" is unwanted: then starts first
            for first, mask in enumerate(problem.constraints.must_be_done):
                for then in range(n):
                    if mask >> then & 1:
                        model.Add(s[then] <= s[first])
        self.makespan = model.NewIntVar(0, horizon, "makespan")
        for i in range(n):
            model.Add(self.makespan >= e[i])

        # Eq. 18: base of the agent doing it, corrections, setup (set by the circuits).
        nominal = [sum(self.does[g][i] * data.base[g][i] for g in agents)
                   + data.fixed_correction[i] for i in range(n)]
        self.finished_before: dict[tuple[int, int], object] = {}
        for k in range(n):
            for i in range(n):
                if data.corrections[k][i] and data.free(k, i):
                    y = model.NewBoolVar(f"y{k}_{i}")
                    model.Add(e[k] <= s[i]).OnlyEnforceIf(y)
                    model.Add(s[i] <= e[k]).OnlyEnforceIf(y.Not())
                    self.finished_before[k, i] = y
                    nominal[i] += data.corrections[k][i] * y
        self.arcs: dict[str, dict[tuple[int, int], object]] = {}
        fatigue = law is not None and any(data.loads)
        if fatigue:
            self._fatigue_variables(law)
        linked = fatigue or human_always_starts
        if linked:  # the human's previous task's end and next task's start, per task
            self.previous_end = [model.NewIntVar(0, horizon, f"pe{i}") for i in range(n)]
            self.next_start = [model.NewIntVar(0, horizon, f"ns{i}") for i in range(n)]
        for g in agents:
            self._circuit(g, nominal, linked and g == HUMAN, fatigue and g == HUMAN)
        if human_always_starts:
            self._human_always_starts()
        for i in range(n):
            if never_quicker:
                model.Add(d[i] >= nominal[i])
            elif data.capable[ROBOT][i]:  # the human's time may be anything: the robot's only
                model.Add(d[i] >= nominal[i]).OnlyEnforceIf(self.does[ROBOT][i])
        if data.exact:  # eq. 18 is exact in integer units: a floored time is at most 1 more
            for i in range(n):
                if data.capable[ROBOT][i]:
                    model.Add(d[i] <= nominal[i] + 1).OnlyEnforceIf(self.does[ROBOT][i])
                if human_stretch is not None:  # the human's time is at most this x eq. 18
                    stretch = math.ceil((1 + human_stretch) * _COEFFICIENT_SCALE)
                    model.Add(_COEFFICIENT_SCALE * d[i] <= stretch * nominal[i]
                              + _COEFFICIENT_SCALE).OnlyEnforceIf(self.does[HUMAN][i])
        for g in agents:  # each agent's work fits in the makespan (redundant, for the LP)
            model.Add(sum(self.does[g][i] * least[g][i] for i in range(n)) <= self.makespan)
        if fatigue:
            self._slowdown(nominal, law, least[HUMAN])
            self._fatigue_budget(law)
        model.Minimize(self.makespan)

    def _circuit(self, agent: str, nominal: list, linked: bool, fatigue: bool) -> None:
        """The agent's circuit, its setup times added to ``nominal``; ``linked``: each task's
        neighbours on it (:attr:`previous_end`, :attr:`next_start`, and with ``fatigue`` the
        fatigue at the previous task's end)."""
        data, model, n = self.data, self.model, self.data.n
        tasks = [i for i in range(n) if data.capable[agent][i]]
        node = {i: position + 1 for position, i in enumerate(tasks)}
        setup, setup_of = data.setup[agent], data.setup_of
        arcs = []
        self.arcs[agent] = {}
        s, e = self.start, self.end
        for v in tasks:
            absent = self.does[agent][v].Not()
            arcs.append((node[v], node[v], absent))
            first = model.NewBoolVar(f"{agent}first{v}")
            last = model.NewBoolVar(f"{agent}last{v}")
            arcs.append((0, node[v], first))
            arcs.append((node[v], 0, last))
            self.arcs[agent][-1, v] = first
            nominal[v] += setup[0][v] * first
            if linked:  # the first task starts rested; a task of the other agent: no link
                for literal in (first, absent):
                    model.Add(self.previous_end[v] == s[v]).OnlyEnforceIf(literal)
                    if fatigue:
                        model.Add(self.previous_fatigue[v] == 0).OnlyEnforceIf(literal)
                model.Add(self.next_start[v] == self.makespan).OnlyEnforceIf(last)
                model.Add(self.next_start[v] == e[v]).OnlyEnforceIf(absent)
            for u in tasks:
                if u == v or data.ancestors[u] >> v & 1:
                    continue  # v must be finished before u starts
                x = model.NewBoolVar(f"{agent}x{u}_{v}")
                arcs.append((node[u], node[v], x))
                self.arcs[agent][u, v] = x
                model.Add(e[u] <= s[v]).OnlyEnforceIf(x)
                if setup[setup_of[u]][v]:
                    nominal[v] += setup[setup_of[u]][v] * x
                if linked:
                    model.Add(self.previous_end[v] == e[u]).OnlyEnforceIf(x)
                    model.Add(self.next_start[u] == s[v]).OnlyEnforceIf(x)
                    if fatigue:
                        model.Add(self.previous_fatigue[v] == self.fatigue_end[u]
                                  ).OnlyEnforceIf(x)
        if arcs:
            idle = model.NewBoolVar(f"{agent}idle")  # the depot alone: the agent does nothing
            arcs.append((0, 0, idle))
            for v in tasks:
                model.AddImplication(idle, self.does[agent][v].Not())
            model.AddCircuit(arcs)

    def _human_always_starts(self) -> None:
        """The dynamics' rule that the team never stalls, read for the human: whenever nothing
        is in progress (at 0, at a completion that leaves both idle) the human, who may do
        every open task, starts one. So the human starts at 0, the robot starts a task only
        while the human works (or as it starts), and the human waits only while one robot
        task runs, started before the human's wait began (not after a task it waits for)."""
        data, model, n = self.data, self.model, self.data.n
        s, e = self.start, self.end
        human, robot = self.does[HUMAN], self.does[ROBOT]
        for v in range(n):
            model.Add(s[v] == 0).OnlyEnforceIf(self.arcs[HUMAN][-1, v])
        for r in range(n):
            if not data.capable[ROBOT][r]:
                continue
            covers = []
            for h in range(n):
                if h == r or not data.free(h, r):
                    continue
                c = model.NewBoolVar(f"c{r}_{h}")  # the human works on h as r starts
                model.AddImplication(c, human[h])
                model.Add(s[h] <= s[r]).OnlyEnforceIf(c)
                model.Add(s[r] <= e[h]).OnlyEnforceIf(c)
                covers.append(c)
            model.AddBoolOr(covers).OnlyEnforceIf(robot[r])
        for u in range(n):
            waits = model.NewBoolVar(f"w{u}")  # the human waits after u
            model.Add(self.next_start[u] <= e[u]).OnlyEnforceIf(waits.Not())
            model.AddImplication(waits, human[u])
            covers = []
            for r in range(n):
                if r == u or not data.capable[ROBOT][r] or not data.free(u, r):
                    continue
                z = model.NewBoolVar(f"z{u}_{r}")  # r runs through the human's wait
                model.AddImplication(z, robot[r])
                model.Add(s[r] <= e[u]).OnlyEnforceIf(z)
                model.Add(e[r] >= self.next_start[u]).OnlyEnforceIf(z)
                covers.append(z)
            model.AddBoolOr(covers).OnlyEnforceIf(waits)

    def _fatigue_variables(self, law: FatigueLaw) -> None:
        top = _floor(law.limit, FATIGUE_SCALE)
        n, model = self.data.n, self.model
        self.fatigue_start = [model.NewIntVar(0, top, f"fs{i}") for i in range(n)]
        self.fatigue_end = [model.NewIntVar(0, top, f"fe{i}") for i in range(n)]
        #: The fatigue at the end of the human's task before.
        self.previous_fatigue = [model.NewIntVar(0, top, f"pf{i}") for i in range(n)]

    def _slowdown(self, nominal: list, law: FatigueLaw, least: list[int]) -> None:
        """The rest before, the work law and the slowed duration of each task the human does."""
        data, model, m, q, t = self.data, self.model, _COEFFICIENT_SCALE, FATIGUE_SCALE, \
            TIME_SCALE
        mu = law.recovery_rate
        for i in range(data.n):
            does = self.does[HUMAN][i]
            # The rest: F_start >= F exp(-mu g) >= F exp(-mu g0) (1 - mu (g - g0)) for each
            # tangent point g0, with F g below (F' + 1)(g' + 1) in integer units.
            gap = model.NewIntVar(0, self.horizon, f"g{i}")
            model.Add(gap == self.start[i] - self.previous_end[i])
            product = model.NewIntVar(0, self.horizon * _floor(law.limit, q), f"fg{i}")
            model.AddMultiplicationEquality(product, [self.previous_fatigue[i], gap])
            over = product + self.previous_fatigue[i] + gap + 1  # > F g in units of 1 / (q t)
            for x0 in RECOVERY_TANGENTS:
                a = math.exp(-x0) * (1 + x0)
                b = mu * math.exp(-x0)
                model.Add(t * m * self.fatigue_start[i] >= math.floor(a * t * m)
                          * self.previous_fatigue[i] - math.ceil(b * m) * over - t * m)
            # The work: F_end >= 1 - (1 - F_start) exp(-lambda l d), with d >= the least time,
            # and beyond it at least the slope at the longest time.
            rate = law.fatigue_rate * data.loads[i]
            keep = math.exp(-rate * least[i] / t)
            longest = data.most_time(i) * (1 + law.slowdown * law.limit)
            slope = (1 - law.limit) * rate * math.exp(-rate * longest / t) / t  # per unit
            model.Add(m * self.fatigue_end[i] >= math.floor(keep * m) * self.fatigue_start[i]
                      + math.floor(q * (1 - keep) * m) - m
                      + math.floor(q * slope * m) * (self.duration[i] - 1 - least[i])
                      ).OnlyEnforceIf(does)
            slow = math.floor(law.slowdown * least[i])
            if slow:
                model.Add(q * self.duration[i] >= q * nominal[i] + slow * self.fatigue_start[i]
                          - q + 1).OnlyEnforceIf(does)

    def _fatigue_budget(self, law: FatigueLaw) -> None:
        """The human's work over the whole assembly, bounded by what its fatigue limit and its
        rests allow (a cut of the fatigue law, summed over time).

        While it works on load ``l`` fatigue grows at ``lambda l (1 - F) >= lambda l (1 -
        limit)``; while idle it falls at ``mu F <= mu limit``; it starts at 0 and never passes
        the limit. So ``sum over its tasks of (lambda (1 - limit) l + mu limit) d <= limit +
        mu limit M``, with ``M`` the makespan (its idle time is at most ``M`` minus its work).
        """
        data, model, n = self.data, self.model, self.data.n
        scale = FATIGUE_SCALE * TIME_SCALE
        human = []
        for i in range(n):
            worked = model.NewIntVar(0, self.horizon, f"h{i}")  # d if the human does i, else 0
            model.Add(worked >= self.duration[i]).OnlyEnforceIf(self.does[HUMAN][i])
            human.append(worked)
        rest = law.recovery_rate * law.limit
        weights = [math.floor(scale * (law.fatigue_rate * (1 - law.limit) * data.loads[i]
                                       + rest) / TIME_SCALE) for i in range(n)]
        ceiling = (math.ceil(scale * law.limit) + sum(math.ceil(w * 1.0) + 1 for w in weights)
                   + math.ceil(scale * rest / TIME_SCALE) * (self.makespan + 1))
        model.Add(sum(w * h for w, h in zip(weights, human, strict=True)) <= ceiling)
        least = [data.least_time(HUMAN, i) for i in range(n)]  # the same on the booleans (LP)
        model.Add(sum(w * max(0, m - 1) * self.does[HUMAN][i]
                      for i, (w, m) in enumerate(zip(weights, least, strict=True)))
                  <= ceiling)

    def hint(self, plan: dict[str, list[tuple[int, float, float]]]) -> None:
        """Hint an assembly: per agent its ``(task, start, end)`` in t.u."""
        for agent, works in plan.items():
            for i, start, end in works:
                self.model.AddHint(self.start[i], min(self.horizon, _floor(start)))
                self.model.AddHint(self.end[i], min(self.horizon, _floor(end)))
                for g, literals in self.does.items():
                    if not isinstance(literals[i], int):
                        self.model.AddHint(literals[i], g == agent)

    def schedule(self, value: object) -> dict[str, list[tuple[int, float, float]]]:
        """Per agent its tasks as ``(task, start, end)`` in t.u., in start order, from a
        solution's ``value`` (a solver's or a callback's ``Value``)."""
        plan: dict[str, list[tuple[int, float, float]]] = {HUMAN: [], ROBOT: []}
        for i in range(self.data.n):
            agent = next(g for g, literals in self.does.items()
                         if not isinstance(literals[i], int) and value(literals[i]))
            plan[agent].append((i, value(self.start[i]) / TIME_SCALE,
                                value(self.end[i]) / TIME_SCALE))
        for works in plan.values():
            works.sort(key=lambda work: (work[1], work[2], work[0]))
        return plan
