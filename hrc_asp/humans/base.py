"""The protocol of a human model, and what the environment tells it.

A human model is what the human-robot environment knows about its human: how long a task
takes this human now, how fatigue changes while working and resting, whether a finished
assembly is unwanted, and, when the human is simulated rather than learning, which action to
take. Subclass :class:`HumanModel` and register it (see :mod:`hrc_asp.humans.registry`); its
:attr:`HumanModel.pruning` (a :class:`Pruning`) declares what the exact team search may prune
by.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from itertools import compress
from typing import Any, ClassVar

import numpy as np

from hrc_asp.errors import ConfigurationError
from hrc_asp.problem.model import AssemblyProblem

WAIT_NAME = "WAIT"


@dataclass(frozen=True)
class Decision:
    """What a simulated human sees when it must act (actions are task indices; WAIT is last)."""

    action_mask: np.ndarray  # booleans, length n_tasks + 1; the last entry is WAIT
    durations: tuple[float, ...]  # the human's time for each task if started now (inf: invalid)
    done_mask: int  # bit a: task a is finished
    started: tuple[int, ...]  # tasks in the order they were started, by either agent
    robot_busy: bool
    clock: float
    #: The action the robot takes at this decision when the human can see it (it acted first:
    #: ``RobotAssist-v0``, a simulated human in the PettingZoo environment); None otherwise.
    robot_plan: int | None = None

    @property
    def wait(self) -> int:
        return len(self.action_mask) - 1

    @classmethod
    def quick(cls, action_mask: np.ndarray, durations: tuple[float, ...], done_mask: int,
              started: tuple[int, ...], robot_busy: bool, clock: float,
              robot_plan: int | None = None) -> Decision:
        """The same as ``Decision(...)`` with these fields, built without the frozen
        dataclass's per-field ``object.__setattr__`` (the team dynamics' hot path, for speed)."""
        decision = object.__new__(cls)
        decision.__dict__.update(action_mask=action_mask, durations=durations,
                                 done_mask=done_mask, started=started, robot_busy=robot_busy,
                                 clock=clock, robot_plan=robot_plan)
        return decision


@dataclass(frozen=True)
class Pruning:
    """What a human model promises the exact team search (:func:`~hrc_asp.solver.team.solve_team`),
    which prunes by it.

    A model declares it as its class attribute :attr:`HumanModel.pruning`. A promise left
    False is always sound: the search then expands more nodes and finds the same optimum. A
    promise that does not hold can make the search miss the optimum.
    """

    #: ``duration(a, t) >= t`` in every state: the human is never quicker than eq. 18, so the
    #: search's lower bound may count the human's eq. 18 time (else 0).
    never_quicker: bool = False
    #: The verdict (:meth:`HumanModel.judge`) is the problem's preference rules on the start
    #: order (and, with :attr:`fatigue_verdict`, a peak fatigue over the limit), and the
    #: model's state is its :attr:`~HumanModel.fatigue` alone, nothing depending on the clock:
    #: a start that breaks a rule is cut, and of two nodes alike but for their clock and peak
    #: fatigue, the one reached later and more tired is cut.
    dominance: bool = False
    #: With :attr:`dominance`: the verdict is also "unwanted" once the peak fatigue passed
    #: :attr:`~HumanModel.fatigue_limit`, so a node past it is cut.
    fatigue_verdict: bool = False


#: Per promise of :class:`Pruning`: the methods it is about. A subclass that overrides one of
#: them without declaring its own ``pruning`` loses that promise.
PRUNING_METHODS: dict[str, tuple[str, ...]] = {
    "never_quicker": ("duration",),
    "dominance": ("judge", "duration", "work", "rest", "fatigue", "fatigue_limit",
                  "fatigue_after_task", "fatigue_after_idle"),
    "fatigue_verdict": ("judge", "fatigue_limit"),
}


@dataclass(frozen=True)
class FinishedAssembly:
    """A finished team assembly, for the human to judge."""

    started: tuple[int, ...]  # task indices in start order (both agents)
    human_tasks: tuple[int, ...]
    robot_tasks: tuple[int, ...]
    makespan: float
    peak_fatigue: float


class HumanModel(ABC):
    """A human of the human-robot team. The defaults describe a human who never tires.

    ``options`` are the model's parameters: the problem file's ``[human]`` table (when its
    ``model`` is this model's name), overridden by keyword arguments. An unknown option raises
    :class:`~hrc_asp.errors.ConfigurationError`.
    """

    #: Registry name; parameters this model accepts, with their defaults.
    name: ClassVar[str] = ""
    defaults: ClassVar[dict[str, Any]] = {}
    #: What the exact team search may prune by (see :class:`Pruning`). This base model never
    #: tires and judges by the preference rules: its own methods keep every promise but the
    #: fatigue verdict. A subclass declares its own; one that declares none keeps the promises
    #: of its parent whose methods (:data:`PRUNING_METHODS`) it does not override.
    pruning: ClassVar[Pruning] = Pruning(never_quicker=True, dominance=True)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "choose" in cls.__dict__ and "choice_probabilities" not in cls.__dict__:
            # A new choice rule without its probabilities: the parent's would not describe it.
            cls.choice_probabilities = HumanModel.choice_probabilities
        if "pruning" in cls.__dict__:
            return  # declared by the subclass itself
        parent = next(base for base in cls.__mro__[1:] if "pruning" in base.__dict__)
        kept = {promise: getattr(parent.pruning, promise) and all(
                    getattr(cls, method) is getattr(parent, method) for method in methods)
                for promise, methods in PRUNING_METHODS.items()}
        cls.pruning = Pruning(**kept)

    def __init__(self, problem: AssemblyProblem, **options: Any) -> None:
        self.problem = problem
        table = problem.human_options
        given = {k: v for k, v in table.items() if k != "model"} \
            if self.name and table.get("model") == self.name else {}
        given.update(options)
        unknown = sorted(set(given) - set(self.defaults))
        if unknown:
            known = ", ".join(self.defaults) or "none"
            raise ConfigurationError(f"human model {self.name!r}: unknown option {unknown[0]!r} "
                                     f"(known: {known})")
        self.options: dict[str, Any] = {**self.defaults, **given}
        self.rng = np.random.default_rng()

    def reset(self, rng: np.random.Generator) -> None:
        """Start a new assembly (rested); ``rng`` is the environment's seeded generator."""
        self.rng = rng

    @property
    def fatigue(self) -> float:
        """Current fatigue in [0, 1); 0 for a human who never tires."""
        return 0.0

    def duration(self, action: int, nominal: float) -> float:
        """How long task ``action`` takes this human if started now (``nominal``: eq. 18)."""
        return nominal

    def work(self, action: int, dt: float) -> None:
        """Update the human's state after working ``dt`` time units on task ``action``."""
        return None  # the default human never tires

    def rest(self, dt: float) -> None:
        """Update the human's state after ``dt`` idle time units."""
        return None

    @property
    def fatigue_limit(self) -> float | None:
        """The fatigue this human should not pass (the team's fatigue constraint); None: none."""
        return None

    def fatigue_after_task(self, action: int, nominal: float, fatigue: float) -> float:
        """The fatigue at the end of task ``action`` (eq. 18 time ``nominal``) started at
        ``fatigue``, without changing the human; for the team's fatigue constraint.

        It must not decrease when ``fatigue`` grows. The default human never tires.
        """
        return fatigue

    def fatigue_after_idle(self, fatigue: float, dt: float) -> float:
        """The fatigue after ``dt`` idle time units from ``fatigue``, without changing the
        human (non-increasing in ``dt``; exactly what :meth:`rest` would reach)."""
        return fatigue

    def judge(self, assembly: FinishedAssembly) -> bool:
        """Whether the human finds the finished assembly unwanted (default: preference rules)."""
        return self.problem.is_unwanted(self.problem.ids_of(assembly.started))

    @abstractmethod
    def choose(self, decision: Decision) -> int:
        """The action the simulated human takes (a valid one: see ``decision.action_mask``).

        Called only when the human is idle: while it works, WAIT is its only valid action and
        the environments (``RobotAssist-v0``,
        :func:`~hrc_asp.policies.team.evaluate.play_team_episode`) take it without asking, so
        a model must not count on a call (or a random draw) at every team step.
        """

    def choice_probabilities(self, decision: Decision) -> np.ndarray | None:
        """The probability of each action (the ``n_tasks + 1`` of ``decision.action_mask``,
        WAIT last) that :meth:`choose` takes it now, without drawing; None: the model does not
        say (the default, and that of a subclass that overrides :meth:`choose` alone).

        The probabilities sum to 1 and are 0 on invalid actions; a deterministic model puts
        all of it on the action :meth:`choose` returns.
        """
        return None


def one_hot(decision: Decision, action: int) -> np.ndarray:
    """The probabilities of a deterministic choice: 1 on ``action``, 0 elsewhere."""
    probabilities = np.zeros(len(decision.action_mask), dtype=np.float64)
    probabilities[action] = 1.0
    return probabilities


def quickest_wanted_task(problem: AssemblyProblem, decision: Decision) -> int:
    """The quickest valid task that breaks no preference rule (else the quickest; else WAIT)."""
    mask = decision.action_mask.tolist()  # a list reads quicker than the array (speed)
    tasks = list(compress(range(len(mask) - 1), mask))  # the valid tasks, in index order
    if not tasks:
        return decision.wait
    rules = problem.constraints
    concerned = rules.concerned  # a task no rule names never breaks one (checks skipped: speed)
    wanted = tasks
    if not concerned.isdisjoint(tasks):
        started = decision.started
        last = started[-1] if started else -1
        started_mask = 0
        for a in started:
            started_mask |= 1 << a
        wanted = [a for a in tasks if a not in concerned
                  or not rules.breaks(a, started_mask, last)]
    # The quickest, the lower index among equal times: the tasks are in index order and
    # min() keeps the first of equal keys.
    return min(wanted or tasks, key=decision.durations.__getitem__)
