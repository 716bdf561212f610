"""Exact reference beyond the DP: the best wanted sequence as a CP-SAT model (OR-Tools).

The deterministic problem (eq. 17-18) is a sequencing problem with sequence-dependent costs:

- a circuit (``AddCircuit``) over the tasks and one dummy node: the arc ``u -> v`` says that
  ``v`` directly follows ``u``; the arc from the dummy picks the first task, the arc into it
  the last;
- a position integer per task, linked to the arcs (``0`` for the first task, ``p[v] = p[u] +
  1`` along an arc), with each task's precedence as ``p[u] < p[v]``;
- the tool change of eq. 18 as a cost on the arcs between tasks of different tools, and on
  the arc from the dummy when ``first_pickup_is_change`` makes picking up the first tool a
  change (as the MDP and the DP charge it);
- an order boolean per pair of tasks with a time correction whose order is not fixed by
  precedence (``y_k`` of eq. 18: true when ``k`` is done before ``i``), equal to
  ``p[k] < p[i]``; corrections whose order precedence fixes are constants;
- the preference rules of :class:`~hrc_asp.problem.model.PreferenceConstraints` as hard
  constraints, since the model looks for the best *wanted* sequence: an "adjacent" rule
  removes its arc, a "before" rule (``first`` before ``then`` is unwanted) adds ``p[then] <
  p[first]``, a "position" rule forbids that value of the task's position;
- redundant bounds that make the proven lower bound useful: every tool is entered at least
  once, so at least (tools - 1) changes are paid; the corrections alone form a linear
  ordering problem, solved first as its own CP-SAT model (a quarter of the time limit) whose
  proven bound caps the corrections' sum from below and whose order is a hint; and the tool
  changes alone (the model without corrections, 15 % of the time limit) give a bound on the
  changes' sum that counts what precedence forces.

Times are the DP's exact integers (:class:`~hrc_asp.solver.dp.IntegerTimes`), so the
objective, its proven bound and the DP's optimum compare exactly. CP-SAT runs with a fixed
random seed: with one worker the same call gives the same answer; with several workers (the
default: all cores) its search path depends on thread timing, so the sequence and, when it
stops on the time limit, the time and bound may vary from run to run. What an ``optimal``
answer guarantees is its time (the best wanted time), not which optimal sequence it shows.
"""

from __future__ import annotations

import math
import time as time_module
from dataclasses import dataclass

from hrc_asp.checks import check_integer
from hrc_asp.errors import ConfigurationError, SolverLimitError
from hrc_asp.problem.graph import ancestor_masks
from hrc_asp.problem.io import load_problem
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.solver.dp import IntegerTimes
from hrc_asp.solver.limits import check_task_count

#: Default time limit of a CP-SAT solve, in seconds.
DEFAULT_TIME_LIMIT = 60.0
#: Share of the time limit the order relaxation (the bound on the corrections) may use.
ORDER_BOUND_SHARE = 0.25
#: Share of the time limit the tool-change relaxation (the bound on the changes) may use.
CHANGE_BOUND_SHARE = 0.15


@dataclass(frozen=True)
class ReferenceSolution:
    """The best wanted sequence an exact method found, with what it proved about it.

    ``status`` is ``"optimal"`` (``time`` is the best wanted time), ``"feasible"`` (the time
    limit stopped the search: ``time`` is the best found, ``lower_bound`` a proven bound on
    the best wanted time), ``"infeasible"`` (proven: every feasible sequence is unwanted) or
    ``"unknown"`` (the time limit passed before any sequence was found). ``optimal`` is true
    for the first and the third. ``method`` is ``"dp"`` or ``"cp-sat"``. ``wanted_sequences``
    (the number of wanted sequences) is known only to the DP; ``None`` from CP-SAT.
    """

    problem: str
    tasks: int
    time: float | None
    sequence: tuple[int, ...] | None
    optimal: bool
    lower_bound: float | None
    method: str
    status: str
    wall_time: float | None = None
    wanted_sequences: int | None = None

    @property
    def gap(self) -> float | None:
        """``(time - lower_bound) / time``: 0 when optimal, ``None`` when either is missing."""
        if self.time is None or self.lower_bound is None:
            return None
        return 0.0 if self.time == self.lower_bound else (
            (self.time - self.lower_bound) / abs(self.time) if self.time else math.inf)

    def solve_dict(self) -> dict[str, object]:
        """The JSON document of ``hrc-asp solve --json``."""
        return {
            "time": self.time,
            "sequence": None if self.sequence is None else list(self.sequence),
            "optimal": self.optimal,
            "lower_bound": self.lower_bound,
            "method": self.method,
            "status": self.status,
            "gap": self.gap,
            "wanted_sequences": self.wanted_sequences,
        }


def solve_cpsat(problem: AssemblyProblem | str, *, time_limit: float = DEFAULT_TIME_LIMIT,
                num_workers: int = 0, seed: int = 0, log: bool = False,
                deterministic_limit: float | None = None) -> ReferenceSolution:
    """The best wanted sequence by CP-SAT, within ``time_limit`` seconds (see the module doc).

    ``num_workers=0`` lets CP-SAT use every core. ``deterministic_limit`` also bounds CP-SAT's
    deterministic time (its machine-independent measure of work): with one worker and the
    search stopped by it, the same call gives the same answer on any machine. Raises
    :class:`SolverLimitError` when CP-SAT rejects the model (times whose exact integers are too
    large for it).
    """
    if not (isinstance(time_limit, int | float) and time_limit > 0 and math.isfinite(time_limit)):
        raise ConfigurationError(f"time_limit must be a positive number, got {time_limit!r}")
    check_integer(num_workers, "num_workers", 0)
    check_integer(seed, "CP-SAT's seed", 0, 2**31 - 1,
                  what=f"an integer from 0 to {2**31 - 1} (a 32-bit signed integer)")
    from ortools.sat.python import cp_model

    problem = load_problem(problem)
    check_task_count(problem)
    start = time_module.perf_counter()
    times = IntegerTimes(problem)

    def solver_for(share: float) -> object:
        """A solver for a relaxation, with ``share`` of the limits."""
        return _solver(cp_model, share * time_limit, num_workers, seed,
                       None if deterministic_limit is None else share * deterministic_limit)

    relaxations = solver_for(ORDER_BOUND_SHARE), solver_for(CHANGE_BOUND_SHARE)
    order_bound, order_hint = _order_relaxation(problem, times, cp_model, relaxations[0])
    change_bound = _change_relaxation(problem, times, cp_model, relaxations[1])
    model = _Model(problem, times, cp_model, order_bound, order_hint, change_bound)
    # The search gets what the relaxations left: of the wall time, and of the deterministic
    # time (machine-independent, so one worker stays reproducible).
    solver = _solver(cp_model, float(time_limit) - (time_module.perf_counter() - start),
                     num_workers, seed, None if deterministic_limit is None else
                     float(deterministic_limit) - sum(map(_deterministic_time, relaxations)))
    solver.parameters.log_search_progress = log
    status = solver.Solve(model.model)
    names = {cp_model.OPTIMAL: "optimal", cp_model.FEASIBLE: "feasible",
             cp_model.INFEASIBLE: "infeasible", cp_model.UNKNOWN: "unknown"}
    if status not in names:
        raise SolverLimitError(f"{problem.source}: CP-SAT cannot take this model "
                               f"({solver.StatusName(status)}: "
                               f"{model.model.Validate() or 'no reason given'})")
    name = names[status]
    time = sequence = bound = None
    if status in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        order = sorted(range(problem.n_tasks), key=lambda i: solver.Value(model.position[i]))
        sequence = tuple(problem.ids_of(order))
        value = int(solver.Value(model.objective))  # exact (ObjectiveValue is a double)
        time = model.times.to_time(value)
        bound = time if status == cp_model.OPTIMAL else model.times.to_time(
            min(value, math.ceil(solver.BestObjectiveBound() - 1e-6)))
    elif status == cp_model.UNKNOWN and math.isfinite(solver.BestObjectiveBound()):
        bound = model.times.to_time(math.ceil(solver.BestObjectiveBound() - 1e-6))
    return ReferenceSolution(
        problem=problem.name, tasks=problem.n_tasks, time=time, sequence=sequence,
        optimal=status in (cp_model.OPTIMAL, cp_model.INFEASIBLE), lower_bound=bound,
        method="cp-sat", status=name, wall_time=time_module.perf_counter() - start)


class _Model:
    """The CP-SAT model of the best wanted sequence (see the module doc)."""

    def __init__(self, problem: AssemblyProblem, times: IntegerTimes, cp_model: object,
                 order_bound: int | None, order_hint: list[int] | None,
                 change_bound: int | None = None, with_corrections: bool = True) -> None:
        """Build the model; ``with_corrections=False`` leaves the corrections out, so the
        objective is the changes' sum alone (the tool-change relaxation)."""
        n = problem.n_tasks
        self.times = times
        rules = problem.constraints
        model = self.model = cp_model.CpModel()
        # The precedence of wanted sequences ("before" rules included): it fixes more orders,
        # removes more arcs and narrows the positions. Cyclic, it leaves no wanted sequence;
        # the real precedence then shapes the model and the constraints below prove that.
        ancestors = ancestor_masks(rules.wanted_prerequisites)
        if any(ancestors[i] >> i & 1 for i in range(n)):
            ancestors = ancestor_masks(problem.prerequisite_masks)
        # before[i][j]: precedence puts i before j.
        before = [[bool(ancestors[j] >> i & 1) for j in range(n)] for i in range(n)]
        n_descendants = [sum(before[i]) for i in range(n)]
        self.position = [
            model.NewIntVar(ancestors[i].bit_count(), n - 1 - n_descendants[i], f"p{i}")
            for i in range(n)]
        p = self.position
        constant = sum(times.base)
        terms: list[tuple[object, int]] = []

        # The circuit: node 0 is the dummy (start and end), node i + 1 is task i.
        arcs = []
        setup, setup_of = times.setup, problem.times.setup_of  # eq. 18's setup times
        first_change = min(setup[0])  # what taking the first setup up costs at least
        for i in range(n):
            if not ancestors[i]:  # only a task waiting for none can be first
                start = model.NewBoolVar(f"first{i}")
                arcs.append((0, i + 1, start))
                model.Add(p[i] == 0).OnlyEnforceIf(start)
                if setup[0][i]:
                    terms.append((start, setup[0][i]))
            if not n_descendants[i]:
                arcs.append((i + 1, 0, model.NewBoolVar(f"last{i}")))
        for u in range(n):
            for v in range(n):
                # v right after u: impossible when precedence puts v before u, when some task
                # must come between them, or when an adjacency rule forbids it.
                if u == v or before[v][u] or u in rules.forbidden_after[v]:
                    continue
                if any(before[u][w] and before[w][v] for w in range(n)):
                    continue
                arc = model.NewBoolVar(f"x{u}_{v}")
                arcs.append((u + 1, v + 1, arc))
                model.Add(p[v] == p[u] + 1).OnlyEnforceIf(arc)
                if setup[setup_of[u]][v]:
                    terms.append((arc, setup[setup_of[u]][v]))
        model.AddCircuit(arcs)
        model.AddAllDifferent(p)

        # Precedence, with the "before" rules as more of it (first before then is unwanted);
        # direct prerequisites suffice: the rest follows.
        for j, mask in enumerate(rules.wanted_prerequisites):
            for i in range(n):
                if mask >> i & 1:
                    model.Add(p[i] < p[j])
        # Preference rules: "position".
        for i in range(n):
            for position in rules.forbidden_positions[i]:
                model.Add(p[i] != position)

        # Corrections (eq. 18): y_k = k done before i.
        order: dict[tuple[int, int], object] = {}
        correction_terms: list[tuple[object, int]] = []
        for k in range(n if with_corrections else 0):
            for i in range(n):
                delta = int(times.corrections[k, i])
                if not delta or before[i][k]:
                    continue  # no correction, or k always after i
                if before[k][i]:
                    constant += delta
                    continue
                pair = (min(k, i), max(k, i))
                if pair not in order:
                    lo, hi = pair
                    y = model.NewBoolVar(f"y{lo}_{hi}")
                    model.Add(p[lo] < p[hi]).OnlyEnforceIf(y)
                    model.Add(p[lo] > p[hi]).OnlyEnforceIf(y.Not())
                    order[pair] = y
                y = order[pair]
                correction_terms.append((y if k < i else y.Not(), delta))
        # Cuts the search would otherwise have to find (they remove no integer solution): every
        # setup's tasks are entered at least once from another setup or from the start, so at
        # least (number of setups - 1) changes are paid.
        entering: dict[int, list] = {}
        for tail, head, literal in arcs:
            if head and (not tail or setup_of[tail - 1] != setup_of[head - 1]):
                entering.setdefault(setup_of[head - 1], []).append(literal)
        for literals in entering.values():
            model.AddBoolOr(literals)
        changes = cp_model.LinearExpr.WeightedSum([t[0] for t in terms], [t[1] for t in terms])
        corrections = cp_model.LinearExpr.WeightedSum([t[0] for t in correction_terms],
                                                      [t[1] for t in correction_terms])
        if times.least_change:
            model.Add(changes >= (len(entering) - 1) * times.least_change + first_change)
        if change_bound is not None:
            model.Add(changes >= change_bound)
        if not with_corrections:
            self.objective = changes
            model.Minimize(changes)
            return
        if order_bound is not None:
            model.Add(corrections >= order_bound - (constant - sum(times.base)))
        if order_hint is not None:
            for i, value in enumerate(order_hint):
                model.AddHint(p[i], value)
        self.objective = changes + corrections + constant
        model.Minimize(self.objective)


def _solver(cp_model: object, time_limit: float, num_workers: int, seed: int,
            deterministic_limit: float | None) -> object:
    """A CP-SAT solver with these limits, threads and seed."""
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = max(0.01, float(time_limit))
    solver.parameters.num_workers = num_workers
    solver.parameters.random_seed = int(seed)
    if deterministic_limit is not None:
        solver.parameters.max_deterministic_time = max(0.001, float(deterministic_limit))
    return solver


def _deterministic_time(solver: object) -> float:
    """The deterministic time a relaxation's solver spent (0 when it had nothing to solve)."""
    try:
        return float(solver.deterministic_time)
    except RuntimeError:  # never solved: the relaxation returned before building its model
        return 0.0


def _change_relaxation(problem: AssemblyProblem, times: IntegerTimes, cp_model: object,
                       solver: object) -> int | None:
    """A proven lower bound on the tool changes' sum (first pickup included), or None.

    The full model without corrections is a sequencing problem over tools alone; its proven
    bound counts the changes that precedence forces (on product-like problems about twice the
    "every tool entered once" bound), which the full model's bound reaches slowly. It is added
    to the full model as a redundant constraint.
    """
    if not times.any_change:
        return None
    relaxed = _Model(problem, times, cp_model, None, None, with_corrections=False)
    status = solver.Solve(relaxed.model)
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE, cp_model.UNKNOWN) or \
            not math.isfinite(solver.BestObjectiveBound()):
        return None
    return math.ceil(solver.BestObjectiveBound() - 1e-6)


def _order_relaxation(problem: AssemblyProblem, times: IntegerTimes, cp_model: object,
                      solver: object) -> tuple[int | None, list[int] | None]:
    """A proven lower bound on the corrections' sum (with their constant part), and an order.

    The corrections of eq. 18 alone make a linear ordering problem: one boolean per pair of
    tasks that precedence leaves free (the "before" rules count as precedence), transitive
    over every three tasks. CP-SAT's bound on it is tight where the full model's is not (the
    positions link the orders only through implications); it is then added to the full model
    as a redundant constraint. The best order found (positions) is a hint for the full model.
    Returns ``(None, None)`` when there are no free corrections or the relaxation is infeasible.
    """
    n = problem.n_tasks
    ancestors = ancestor_masks(problem.constraints.wanted_prerequisites)
    if any(ancestors[i] >> i & 1 for i in range(n)):
        return None, None  # a precedence cycle through "before" rules: the full model says so
    matrix = times.corrections
    if not any(matrix[k, i] and not (ancestors[i] >> k & 1 or ancestors[k] >> i & 1)
               for k in range(n) for i in range(n)):
        return None, None
    model = cp_model.CpModel()
    pair: dict[tuple[int, int], object] = {}

    def precedes(a: int, b: int) -> object:
        if ancestors[b] >> a & 1:
            return 1
        if ancestors[a] >> b & 1:
            return 0
        if a > b:
            return 1 - precedes(b, a)
        if (a, b) not in pair:
            pair[a, b] = model.NewBoolVar(f"y{a}_{b}")
        return pair[a, b]

    for a in range(n):
        for b in range(a + 1, n):
            ab = precedes(a, b)
            for c in range(b + 1, n):
                bc, ac = precedes(b, c), precedes(a, c)
                if not all(isinstance(v, int) for v in (ab, bc, ac)):
                    model.Add(ab + bc - ac <= 1)  # no 3-cycle a < b < c < a
                    model.Add(ab + bc - ac >= 0)  # nor c < b < a < c
    objective = sum(int(matrix[k, i]) * precedes(k, i)
                    for k in range(n) for i in range(n) if matrix[k, i])
    model.Minimize(objective)
    status = solver.Solve(model)
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return None, None
    bound = math.ceil(solver.BestObjectiveBound() - 1e-6)
    position = [sum(1 for k in range(n) if k != i and solver.Value(precedes(k, i)))
                for i in range(n)]
    return bound, position
