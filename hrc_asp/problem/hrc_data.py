"""What a human-robot team needs of a product, derived by a fixed, seeded rule.

Generated problems and the suite's real products give each task a (human) time, a tool and the
precedence, but nothing about a robot beside the human: which tasks it can do, how fast, how
quickly it changes tools, nor how much each task tires the person. :func:`derive_hrc` adds
that, the same way every time for the same key (``"<problem name>+hrc"``, e.g.
``"salbp/gunther+hrc"``), and keeps everything else exactly (task ids, names, base times,
tools, precedence, corrections, preferences and setups):

* one ``numpy.random.default_rng`` seeded by the first 8 bytes of ``sha256(key)``
  (:func:`~hrc_asp.problem.derive.derivation_seed`) makes every draw, in this order;
* **groups**: the tasks are cut into :func:`~hrc_asp.problem.product.default_subassemblies`
  pieces along the depth-first topological order of :mod:`hrc_asp.problem.derive` (sizes
  drawn as there, at least one task each), so a group is a piece of the graph that hangs
  together, a stand-in for a sub-assembly;
* **ergonomic load**: each group draws a level uniformly in [0.3, 0.7] (:data:`LOAD_LEVELS`,
  the airplane's range of loads), as the parts of one sub-assembly weigh and are reached
  alike; each task's relative load is its group's level times ``0.75 + 0.5 q`` (``q``: the
  task's time quantile in the product, 0 for the shortest, 1 for the longest; a longer task
  holds a posture or a force longer) times a factor drawn uniformly in [0.85, 1.15]. The fatigue
  model (:mod:`hrc_asp.humans.fatigue`, Jaber & Neumann 2010) accumulates ``rate * load`` per
  time unit, so how tired a person gets is set by the product's total ``load * time``: the
  relative loads are scaled so that this total is :data:`FATIGUE_WORK`, the airplane's 33 t.u.
  (the human alone on any product then tires as the human alone on the airplane, whose
  fatigued model ends above its limit), and capped at 1. A product longer than the airplane
  thus gets lower loads per task: the person's capacity is spread over more work;
* **capability**: the robot cannot do ``round(0.2 n)`` tasks (:data:`CANNOT_DO_SHARE`; 1 of 8
  on the airplane; none for a single task), drawn without replacement with a weight of 1, plus
  1 for a short task (``q < 1/3``: small parts, hand fastening, fine insertion: dexterous
  work a collaborative arm does badly), plus 1 for a joining task (one that waits for two or
  more tasks, or that no task waits for: where sub-assemblies meet or the product is
  finished, alignment and inspection are left to the person). These criteria are of the
  kind complexity-based allocation uses (Malik & Bilberg 2019, *Complexity-based task
  allocation in human-robot collaborative assembly*, Industrial Robot 46(4), 471-480); the
  share and the weights are this package's choice. At least ``n - round(0.2 n)`` tasks are
  left to the robot, so it always has something to decide;
* **robot durations**: each task the robot can do takes ``base_time * 1.5 * u``, ``u`` drawn
  uniformly in [0.8, 1.25], rounded to 0.1 t.u.: 1.5 (:data:`ROBOT_SPEED`) is the airplane's
  speed factor (collaborative arms run at reduced speed near people, ISO/TS 15066:2016), ``u``
  that some tasks suit the arm better than others (this package's choice). The factor is at
  least 1.2, so the robot is never faster than the person; the tasks it cannot do, and those
  that take no time, keep no robot time;
* **robot tool change**: half the problem's tool change time (:data:`ROBOT_TOOL_CHANGE_SHARE`,
  the airplane's 1 t.u. against 2: an automatic tool changer), none when a ``[[setups]]``
  matrix gives the tool's changes (the robot then changes at the matrix's times);
* **the human**: a problem without a ``[human]`` table gets ``model = "fatigued"`` (the
  airplane's: the simulated person tires at the fatigued model's default rates, which the
  loads above are scaled for); a ``[human]`` table given is kept.

A problem that already carries HRC data (a task's ``robot_time`` or ``ergonomic_load``, or a
``[robot]`` table, as the airplane) is refused: its numbers are measured or chosen, and
deriving the rest around them would mix the two and scale the loads against numbers the
derivation did not make. To change some numbers of a derived product, export it
(``hrc-asp export NAME+hrc -o FILE``) and edit the file, or write an overlay
(:mod:`hrc_asp.problem.hrc_overlay`) on ``NAME+hrc``.
"""

from __future__ import annotations

import bisect
import dataclasses
from pathlib import Path

import numpy as np

from hrc_asp.errors import ProblemError
from hrc_asp.problem.derive import depth_first_order, derivation_seed
from hrc_asp.problem.io import load_problem, register_named_problems
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.parts import RobotSpec
from hrc_asp.problem.product import default_subassemblies

#: The suffix of a problem name that asks for its derived HRC data (``salbp/gunther+hrc``).
HRC_SUFFIX = "+hrc"
#: Each group's load level is drawn uniformly in this range (the airplane's loads).
LOAD_LEVELS = (0.3, 0.7)
#: Each task's own factor on its group's level, drawn uniformly in this range.
LOAD_JITTER = (0.85, 1.15)
#: The product's total ``ergonomic_load * base_time`` (t.u.): the airplane's.
FATIGUE_WORK = 33.0
#: The simulated human of a problem that names none (the ``[human]`` table).
HUMAN_MODEL = "fatigued"
#: The share of the tasks the robot cannot do.
CANNOT_DO_SHARE = 0.2
#: The robot's time over the human's, before each task's own factor (the airplane's).
ROBOT_SPEED = 1.5
#: Each task's own factor on :data:`ROBOT_SPEED`, drawn uniformly in this range.
ROBOT_TASK_FACTORS = (0.8, 1.25)
#: The robot's tool change time as a share of the problem's.
ROBOT_TOOL_CHANGE_SHARE = 0.5


def hrc_fields(problem: AssemblyProblem) -> list[str]:
    """The HRC data ``problem`` carries already (``[]``: none), as field names for a message."""
    found = []
    if any(t.robot_time is not None for t in problem.tasks):
        found.append("tasks.robot_time")
    if any(t.ergonomic_load for t in problem.tasks):
        found.append("tasks.ergonomic_load")
    if problem.robot != RobotSpec():
        found.append("[robot]")
    return found


def time_quantiles(times: list[float]) -> list[float]:
    """Each time's quantile among ``times``: 0 for the shortest, 1 for the longest (ties share
    their mean rank; all 0.5 when every time is the same)."""
    n = len(times)
    if n == 1 or min(times) == max(times):
        return [0.5] * n
    ordered = sorted(times)
    rank = {t: (bisect.bisect_left(ordered, t) + bisect.bisect_right(ordered, t) - 1) / 2
            for t in set(times)}
    return [rank[t] / (n - 1) for t in times]


def _groups(problem: AssemblyProblem, rng: np.random.Generator) -> list[int]:
    """Each action's group: pieces of the depth-first topological order, sizes drawn."""
    n = problem.n_tasks
    order = depth_first_order(problem)
    m = default_subassemblies(n) if n > 1 else 1
    sizes = (1 + rng.multinomial(n - m, [1.0 / m] * m)).tolist()
    group = [0] * n
    start = 0
    for g, size in enumerate(sizes):
        for a in order[start:start + size]:
            group[a] = g
        start += size
    return group


def _loads(problem: AssemblyProblem, rng: np.random.Generator, group: list[int],
           quantile: list[float]) -> list[float]:
    """Each action's ergonomic load (see the module's description)."""
    levels = rng.uniform(*LOAD_LEVELS, size=max(group) + 1)
    jitter = rng.uniform(*LOAD_JITTER, size=problem.n_tasks)
    relative = [float(levels[g]) * (0.75 + 0.5 * q) * float(j)
                for g, q, j in zip(group, quantile, jitter, strict=True)]
    work = sum(r * b for r, b in zip(relative, problem.base_times, strict=True))
    scale = FATIGUE_WORK / work if work > 0 else 0.0
    return [min(1.0, round(r * scale, 4)) for r in relative]


def _cannot_do(problem: AssemblyProblem, rng: np.random.Generator,
               quantile: list[float]) -> tuple[int, ...]:
    """The ids of the tasks the robot cannot do, in action order."""
    n = problem.n_tasks
    count = round(CANNOT_DO_SHARE * n) if n > 1 else 0
    waited_for = {p for t in problem.tasks for p in t.after}
    weight = np.array([1.0 + (q < 1 / 3) + (len(t.after) >= 2 or t.id not in waited_for)
                       for t, q in zip(problem.tasks, quantile, strict=True)])
    chosen = set(rng.choice(n, size=count, replace=False, p=weight / weight.sum()).tolist())
    return tuple(t.id for a, t in enumerate(problem.tasks) if a in chosen)


def derive_hrc(problem: AssemblyProblem, key: str) -> AssemblyProblem:
    """``problem`` with robot capability, robot durations, the robot's tool change time,
    ergonomic loads and (where it has none) a ``[human]`` model derived by this module's rule,
    seeded by ``key``; everything else kept.

    :raises ~hrc_asp.errors.ProblemError: ``problem`` carries HRC data already, or no task
        takes any time (as Mishra & Deb's products, whose objective counts changes).
    """
    given = hrc_fields(problem)
    if given:
        raise ProblemError(f"{problem.source}: carries HRC data already ({', '.join(given)}); "
                           "derived HRC data is only made for problems without any")
    if not any(problem.base_times):
        raise ProblemError(f"{problem.source}: every task takes no time, so there is no work "
                           "to derive ergonomic loads and robot times from")
    rng = np.random.default_rng(derivation_seed(key))
    quantile = time_quantiles(list(problem.base_times))
    group = _groups(problem, rng)
    loads = _loads(problem, rng, group, quantile)
    cannot = _cannot_do(problem, rng, quantile)
    factors = rng.uniform(*ROBOT_TASK_FACTORS, size=problem.n_tasks)
    tasks = tuple(dataclasses.replace(
        t, ergonomic_load=load,
        robot_time=None if t.id in cannot or not t.base_time
        else max(0.1, round(t.base_time * ROBOT_SPEED * f, 1)))
        for t, load, f in zip(problem.tasks, loads, factors.tolist(), strict=True))
    tool_matrix = any(spec.is_tool for spec in problem.setups)
    change = None if tool_matrix else round(ROBOT_TOOL_CHANGE_SHARE * problem.tool_change_time, 2)
    robot = RobotSpec(speed_factor=ROBOT_SPEED, tool_change_time=change, cannot_do=cannot)
    described = (f"{problem.description} " if problem.description else "") + (
        f"HRC data (robot capability and times, its tool change time, ergonomic loads) "
        f"derived by hrc_asp.problem.hrc_data (seeded by {key!r}).")
    human = problem.human or (("model", HUMAN_MODEL),)
    return problem.replace(tasks=tasks, robot=robot, human=human, description=described)


def _named_hrc_problem(text: str) -> AssemblyProblem | None:
    """For :func:`~hrc_asp.problem.io.load_problem`: ``NAME+hrc`` (a built-in, suite entry or
    file, then ``+hrc``) as ``NAME``'s problem with derived HRC data, keyed by its problem
    name (not its path, so a file gives the same data wherever it lies) and named
    ``<its name>+hrc``; None for other names."""
    base = text.removesuffix(HRC_SUFFIX)
    if base == text or not base or Path(text).exists():
        return None  # not such a name, or a file of that name: load_problem reads it
    problem = load_problem(base)
    name = problem.name + HRC_SUFFIX
    return derive_hrc(problem, name).replace(name=name, source=text)


register_named_problems(_named_hrc_problem)
