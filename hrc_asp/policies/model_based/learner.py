"""The model-based learner: Thompson sampling over a time model and a preference belief.

It learns only from what every learner gets from the environment: the observations (done
bits, held tool and any other setup attribute's value held), the action masks, the clock
(``info["assembly_time"]``, read after every step, as a cell's controller logs it) and each
episode's ``unwanted`` verdict from the final info. It never
reads the problem (its times, corrections, preference rules or prerequisites); a test trains
it on an environment whose problem object raises on any attribute access from code outside the
environment and its dynamics.

* Structure: a task's tool (and setup) is the one shown after doing it; a task's prerequisites
  are taken as the intersection of the done sets at which the mask offered it, a superset of
  the true ones, so planned sequences are always feasible.
* Time: a :class:`~hrc_asp.policies.model_based.costs.TimeBelief` chosen by ``time_signal``
  (:func:`time_belief`): ``"step"`` (the default) learns from every step's measured time,
  with sparse corrections and shared setup-change costs
  (:class:`~hrc_asp.policies.model_based.step_belief.StepTimeBelief`); ``"episode"`` is the
  paper-faithful one, which reads each episode's total only
  (:class:`~hrc_asp.policies.model_based.time_model.EpisodeTimeBelief`). Either
  reports its belief as eq. 18's step costs, which is all the planners read.
* Preferences: :class:`~hrc_asp.policies.model_based.preferences.RuleBelief`, from a prior
  structured by the prerequisites the masks show (``rule_prior``). The rules it holds
  likeliest are reported (:meth:`_Belief.report`): in the training result's ``belief``, in
  ``rules.json`` beside a saved policy, by task id as the episode log names the tasks.
* Each episode: draw step costs and a rule set from the posterior, and plan (the exact DP
  over done set and last task where it fits, the solver's local search warm-started from the
  previous plan beyond: :mod:`~hrc_asp.policies.model_based.search_planner`) the fastest sequence
  that avoids the drawn rules, with each rule not yet ruled out priced at ``risk_price`` times
  its ``-log(1 - p)``. If the plan's chance of being unwanted (given every verdict so far:
  :meth:`~hrc_asp.policies.model_based.preferences.RuleBelief.chance_unwanted`) exceeds
  ``risk_bound`` (times ``risk_backoff`` per unwanted assembly in a row), the least risky plan
  (fastest among those) is played instead. The first episode, with nothing known, takes
  random valid actions.

The saved policy plays the least risky sequence, fastest by the posterior mean among those.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from hrc_asp.errors import ConfigurationError, PolicyFileError, ProblemWarning
from hrc_asp.policies.base import Policy, Progress, TrainResult, logged_env
from hrc_asp.policies.model_based.costs import StepCosts, TimeBelief
from hrc_asp.policies.model_based.planner import Model
from hrc_asp.policies.model_based.preferences import RuleBelief, broken_rules, rule_record
from hrc_asp.policies.model_based.rule_prior import rule_prior
from hrc_asp.policies.model_based.search_planner import Planner
from hrc_asp.policies.model_based.step_belief import StepTimeBelief
from hrc_asp.policies.model_based.time_model import EpisodeTimeBelief
from hrc_asp.policies.saved import NpzHeaders, PolicyFields, read_npz, write_npz
from hrc_asp.policies.single_agent import SingleAgentLearner
from hrc_asp.policies.telemetry import Telemetry
from hrc_asp.problem.validation import MAX_TASKS

MODEL_FILE = "model.npz"
#: The belief's likeliest preference rules, beside a saved policy (see :meth:`_Belief.report`).
RULES_FILE = "rules.json"
#: The layout of ``model.npz`` (step costs, prerequisites, risk); 1 was the pair-weight form.
MODEL_FORMAT = 2
#: Penalty per unit of risk in the saved policy's plan: risk first, then time.
SAFE_PRICE = 1e6
#: The saved policy's planning when it replans (see search_planner): the DP's steps at most,
#: the local search's evaluated moves cold and warm (the learner's defaults).
DP_WORK = 300_000
SEARCH_WORK = 1_000_000
WARM_WORK = 300_000
#: The time signals a learner can learn from (see :func:`time_belief`).
TIME_SIGNALS = ("step", "episode")
#: The preference priors a learner can start from: ``"structured"`` (by what the masks show,
#: :func:`~hrc_asp.policies.model_based.rule_prior.rule_prior`) or ``"uniform"``.
RULE_PRIORS = ("structured", "uniform")
#: A rule is reported as held from this presence probability on (at most ``REPORTED`` rules).
HELD = 0.1
REPORTED = 20


def _done(observation: Any, n: int) -> np.ndarray:
    """The done bits of an observation (a ``Dict`` one too)."""
    digits = observation["observation"] if isinstance(observation, dict) else observation
    return np.asarray(digits[:n], dtype=bool)


def _held(observation: Any, n: int, k: int) -> np.ndarray:
    """The values held of the tool and the ``k`` setup attributes beside it (the digits after
    the done bits)."""
    digits = observation["observation"] if isinstance(observation, dict) else observation
    return np.asarray(digits[n:n + 1 + k], dtype=np.int64)


def _setup_count(env: gym.Env, n: int) -> int:
    """How many setup attributes beside the tool the environment's observation shows: its
    digits beyond the done bits, the tool and the history digits (if it observes them)."""
    space = env.observation_space
    if isinstance(space, gym.spaces.Dict) and "observation" in space.spaces:
        space = space["observation"]
    if not isinstance(space, gym.spaces.MultiDiscrete):
        return 0
    history = 2 if getattr(env.unwrapped, "observe_history", False) else 0
    return max(0, len(space.nvec) - n - 1 - history)


def _risk_weights(p: np.ndarray) -> np.ndarray:
    return -np.log1p(-np.minimum(p, 1.0 - 1e-12))


class ModelBasedPolicy(Policy):
    """Plays the planned sequence of a learned model; replans from any other state.

    :param costs: the learned step costs (eq. 18's form).
    :param prereq: ``prereq[a, b]``: ``a`` waits for ``b`` (as the masks showed).
    :param risk: ``-log(1 - p)`` of each candidate rule, as (position, adjacent, before).
    """

    algorithm: ClassVar[str] = "model-based"

    def __init__(self, costs: StepCosts, prereq: np.ndarray, risk: np.ndarray, *,
                 found_wanted: bool = True, max_states: int = 20_000,
                 beam_width: int = 2_000, rules: list[dict[str, Any]] | None = None) -> None:
        self.costs = costs
        self.n_tasks = costs.n_tasks
        self.prereq = np.asarray(prereq, dtype=bool)
        self.risk = np.asarray(risk, dtype=float)
        #: Whether training met a wanted sequence at all.
        self.found_wanted = bool(found_wanted)
        self.max_states, self.beam_width = int(max_states), int(beam_width)
        self.planner = Planner(max_states=self.max_states, beam_width=self.beam_width,
                               search_work=SEARCH_WORK, warm_work=WARM_WORK, skip_tolerance=0.0,
                               dp_work=DP_WORK)
        #: The preference rules training believed present, likeliest first (``rules.json``).
        self.rules = list(rules or [])
        self._plan: list[int] = []
        self._last = -1

    def _model(self) -> Model:
        blocks = self.risk * SAFE_PRICE
        return Model(self.costs, self.prereq, (blocks[0], blocks[1], blocks[2]))

    def act(self, observation: Any, action_mask: np.ndarray) -> int:
        done = _done(observation, self.n_tasks)
        k = int(done.sum())
        valid = np.flatnonzero(action_mask)
        on_plan = len(self._plan) > k and np.array_equal(
            np.flatnonzero(done), np.sort(np.asarray(self._plan[:k], dtype=np.int64)))
        if not on_plan:
            last = self._last if k and 0 <= self._last < self.n_tasks and done[self._last] \
                else -1
            found = self.planner.plan(self._model(), done=done, last=last)
            prefix = [int(a) for a in np.flatnonzero(done)]
            self._plan = prefix + (found.sequence if found is not None else [])
        action = self._plan[k] if len(self._plan) > k else -1
        if action < 0 or not action_mask[action]:
            action = int(valid[0])  # a model that disagrees with the mask: any valid task
        self._last = action
        return int(action)

    def expected_spaces(self) -> tuple[gym.Space | None, gym.Space | None]:
        return None, gym.spaces.Discrete(self.n_tasks)

    def _save_model(self, folder: Path) -> dict[str, Any]:
        arrays = {"base": self.costs.base, "corrections": self.costs.corrections,
                  "transition": self.costs.transition, "prereq": self.prereq,
                  "risk": self.risk}
        meta = {"n_tasks": self.n_tasks, "model": MODEL_FILE, "format": MODEL_FORMAT,
                "found_wanted": self.found_wanted, "max_states": self.max_states,
                "beam_width": self.beam_width, "rules": RULES_FILE}
        write_npz(folder / MODEL_FILE, **arrays)
        (folder / RULES_FILE).write_text(json.dumps({"rules": self.rules}, indent=1) + "\n")
        return meta

    @classmethod
    def _load_model(cls, folder: Path, meta: dict[str, Any]) -> Policy:
        fields = PolicyFields(folder, meta)
        if meta.get("format") != MODEL_FORMAT:
            raise PolicyFileError(f"{folder / 'policy.json'}: 'format' must be {MODEL_FORMAT} "
                                  "(a model-based policy saved by an earlier version holds "
                                  "other arrays; train it again)")
        n = fields.integer("n_tasks", 1, MAX_TASKS)
        found = fields.flag("found_wanted", True)
        max_states = fields.integer("max_states", 1, 10**7)
        beam_width = fields.integer("beam_width", 1, 10**7)
        shapes = {"base": ((n,), "f"), "corrections": ((n, n), "f"),
                  "transition": ((n + 1, n), "f"), "prereq": ((n, n), "b"),
                  "risk": ((3, n, n), "f")}
        path = fields.file("model")
        arrays = read_npz(path, list(shapes), lambda headers: _check_headers(path, shapes, headers))
        for name in ("base", "corrections", "transition", "risk"):
            if not np.isfinite(arrays[name]).all():
                raise PolicyFileError(f"{path}: {name}: holds a value that is not finite")
        if (arrays["risk"] < 0).any():
            raise PolicyFileError(f"{path}: risk: holds a negative value")
        costs = StepCosts(arrays["base"], arrays["corrections"], arrays["transition"])
        return cls(costs, arrays["prereq"], arrays["risk"], found_wanted=found,
                   max_states=max_states, beam_width=beam_width,
                   rules=_read_rules(folder, meta))


def _check_headers(path: Path, shapes: dict[str, tuple[tuple[int, ...], str]],
                   headers: NpzHeaders) -> None:
    """Refuse arrays of other shapes or dtype kinds than ``shapes``, before reading them."""
    for name, (shape, kinds) in shapes.items():
        given, dtype = headers[name]
        if tuple(given) != shape or dtype.kind not in kinds or dtype.hasobject:
            raise PolicyFileError(f"{path}: {name}: expected shape {shape} of kind "
                                  f"{kinds!r}, got {tuple(given)} {dtype}")


def _read_rules(folder: Path, meta: dict[str, Any]) -> list[dict[str, Any]]:
    """The reported rules beside a saved policy (none for a policy saved without them)."""
    if "rules" not in meta:
        return []
    path = PolicyFields(folder, meta).file("rules")
    try:
        rules = json.loads(path.read_text())["rules"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise PolicyFileError(f"{path}: not a rules file ({exc})") from None
    if not isinstance(rules, list) or not all(isinstance(r, dict) for r in rules):
        raise PolicyFileError(f"{path}: 'rules' must be a list of objects")
    return rules


def time_belief(values: np.ndarray, step_times: list[float], hp: dict[str, Any]) -> TimeBelief:
    """The time model ``hp["time_signal"]`` names, started from the first finished episode
    (each task's setup codes ``values``, its step times)."""
    signal = hp["time_signal"]
    if signal == "step":
        return StepTimeBelief(values, step_times,
                              correction_scale=float(hp["correction_prior_scale"]),
                              change_std=float(hp["setup_prior_std"]),
                              noise_std=float(hp["noise_fraction_prior"]),
                              spread=float(hp["posterior_spread"]))
    if signal == "episode":
        return EpisodeTimeBelief(values, float(np.sum(step_times)),
                                 pair_std=float(hp["pair_prior_std"]),
                                 change_std=float(hp["change_prior_std"]),
                                 noise_std=float(hp["noise_prior_std"]),
                                 spread=float(hp["posterior_spread"]))
    raise ConfigurationError(f"model-based: time_signal must be one of {list(TIME_SIGNALS)}, "
                             f"got {signal!r}")


def _planner(hp: Mapping[str, Any]) -> Planner:
    """A planner with the learner's planning hyperparameters."""
    return Planner(max_states=int(hp["max_states"]), beam_width=int(hp["beam_width"]),
                   search_work=int(hp["search_work"]), warm_work=int(hp["warm_work"]),
                   skip_tolerance=float(hp["skip_tolerance"]), dp_work=int(hp["dp_work"]))


class _Belief:
    """The learner's state between episodes: structure, time model, rule belief."""

    def __init__(self, n: int, hp: dict[str, Any], rng: np.random.Generator,
                 n_setups: int = 0) -> None:
        self.n, self.hp, self.rng = n, hp, rng
        #: Each task's values of the tool and the attributes beside it, as the observation
        #: shows them once the task is done (0: not seen yet).
        self.values = np.zeros((n, 1 + n_setups), dtype=np.int64)
        self.prereq = ~np.eye(n, dtype=bool)  # shrinks to what the masks allow
        self.time: TimeBelief | None = None
        self.rules = RuleBelief(n, float(hp["expected_rules"]))
        #: One planner per kind of plan (the sampled model's, the least risky one), each
        #: warm-started from its own previous plan.
        self.planners = tuple(_planner(hp) for _ in range(2))
        self.best_time = np.inf
        self.unwanted_run = 0  # unwanted episodes since the last wanted one
        self._prior_of: np.ndarray | None = None  # the prerequisites the rule prior is of
        #: The task id of each action, as the episode log shows them (-1: not seen yet).
        self.ids = np.full(n, -1, dtype=np.int64)

    def observe(self, done: np.ndarray, mask: np.ndarray) -> None:
        """A step's done bits and mask: an offered task waits for at most the done ones."""
        offered = np.flatnonzero(mask)
        self.prereq[offered] &= done[None, :]

    def _plan(self, model: Model, kind: int) -> Any:
        return self.planners[kind].plan(model)

    def _update_prior(self) -> None:
        """A structured rule prior follows the prerequisites the masks have shown so far."""
        if self.hp["rule_prior"] != "structured" or (
                self._prior_of is not None and np.array_equal(self._prior_of, self.prereq)):
            return
        self._prior_of = self.prereq.copy()
        self.rules.set_prior(rule_prior(self.prereq, float(self.hp["expected_rules"])))

    def next_plan(self) -> list[int] | None:
        """The sequence to try next (None: act at random, nothing is known yet)."""
        if self.time is None or (self.values == 0).any():
            return None
        self._update_prior()
        costs = self.time.sample(self.rng)
        p = self.rules.probabilities()
        risk = _risk_weights(p)
        present = self.rules.sample(self.rng)
        blocks = self.rules.as_blocks
        price = float(self.hp["risk_price"]) * self.time.scale
        forbidden = tuple(b.astype(bool) for b in blocks(present))
        found = self._plan(Model(costs, self.prereq, blocks(risk * price), forbidden), 0)
        if found is not None:
            chance = self.rules.chance_unwanted(broken_rules(found.sequence, self.n))
            bound = float(self.hp["risk_bound"]) * float(self.hp["risk_backoff"]) ** \
                self.unwanted_run
            if chance <= bound:
                return found.sequence
        found = self._plan(Model(costs, self.prereq, blocks(risk * SAFE_PRICE)), 1)
        return None if found is None else found.sequence

    def learn(self, sequence: list[int], step_times: list[float], unwanted: bool) -> None:
        """One finished episode: its actions, each step's measured time, its verdict."""
        if self.time is None:
            self.time = time_belief(self.values, step_times, self.hp)
        self.time.learn(sequence, step_times)
        self.rules.update(sequence, unwanted)
        self.unwanted_run = self.unwanted_run + 1 if unwanted else 0
        if not unwanted and sum(step_times) < self.best_time:  # the start of later searches
            self.best_time = float(sum(step_times))
            for planner in self.planners:
                planner.remember(sequence)

    def report(self) -> dict[str, Any]:
        """What the belief holds of the preferences: the likeliest rules (kind, tasks by id
        and action index, presence probability), and how many candidates are left."""
        self._update_prior()
        ids = self.ids if (self.ids >= 0).all() else None
        held = [rule_record(r, self.n, p, ids) for r, p in self.rules.held(HELD, REPORTED)]
        live = self.rules.live
        return {"rules": held, "candidates": int(live.size), "live": int(live.sum()),
                "unwanted_seen": len(self.rules.clauses),
                "wanted_seen": self.rules.wanted_seen,
                "expected_present": round(float(self.rules.probabilities().sum()), 3)}

    def policy(self) -> ModelBasedPolicy:
        n = self.n
        if self.time is None:
            costs = StepCosts(np.zeros(n), np.zeros((n, n)), np.zeros((n + 1, n)))
        else:
            costs = self.time.mean()
        self._update_prior()
        risk = _risk_weights(self.rules.probabilities()).reshape(3, n, n)
        return ModelBasedPolicy(costs, self.prereq, risk,
                                found_wanted=self.rules.wanted_seen > 0,
                                max_states=int(self.hp["max_states"]),
                                beam_width=int(self.hp["beam_width"]),
                                rules=self.report()["rules"])


class ModelBased(SingleAgentLearner):
    """Thompson sampling on a learned time model and preference belief (see the module).

    With ``telemetry``, each episode records whether it followed a plan (``train/planned``),
    the rules not yet ruled out (``train/live_rules``), how many it holds present with
    probability 0.1 or more (``train/rules_held``), the time model's error on the
    episode's sequence before learning from it (``train/time_error``, t.u.) and the episode
    metrics.
    """

    name: ClassVar[str] = "model-based"
    policy_class: ClassVar[type[Policy]] = ModelBasedPolicy
    version: ClassVar[int] = 4
    # risk_bound and risk_price were chosen on the airplane (20 seeds x 300 episodes, both
    # settings) and five generated 12-task problems; with risk_price 0.01, 2 of 20
    # deterministic airplane seeds settled 1.49 % above the best and never tried the sequences
    # around it. The structured rule prior and exact clause probabilities hold a suspect
    # surer than the uniform prior did (one rule explaining two verdicts: before(8, 2) at 0.89
    # where the airplane's are adjacent(7, 8) and adjacent(8, 2)); with risk_bound 0.6, 2 of
    # 20 deterministic airplane seeds then never tested it and stayed 1.49 % above the best.
    defaults: ClassVar[dict[str, Any]] = {
        "expected_rules": 3.0,  # prior number of preference rules among the candidates
        "rule_prior": "structured",  # how the prior spreads them (see RULE_PRIORS)
        # risk_backoff: the bound is multiplied by it per unwanted assembly in a row, so a
        # learner that keeps meeting unwanted verdicts plays the least risky plan instead
        # (Mukherjee's 94 tasks: 50 of the first 50 unwanted at 1.0, 22 at 0.5; the
        # airplane's 20 seeds in both settings stay within 0.2 % of the best by episode 100)
        "risk_backoff": 0.5,
        "risk_bound": 0.9,  # the largest chance of an unwanted assembly a sampled plan may take
        "risk_price": 0.003,  # time units (of the first episode's time) per unit of -log(1 - p)
        "pair_prior_std": 0.02,  # prior std of a pair's time weight, relative to the first time
        "change_prior_std": 0.05,  # prior std of the tool-change weight, relative
        "noise_prior_std": 0.01,  # prior guess of the time noise, relative
        "posterior_spread": 1.0,  # scale of the time weights' sampled deviation (1: Thompson)
        "time_signal": "step",  # what the time model learns from (see time_belief)
        # the "step" model's priors, in units of the first episode's mean step time (the three
        # above are the "episode" model's); checked on the airplane, 20 seeds in both settings
        "correction_prior_scale": 0.1,  # the horseshoe's global scale of a correction
        "setup_prior_std": 1.0,  # prior std of an attribute's shared change weight
        # prior guess of the noise std relative to a step's time; 0.01 and 0.001 let 1 and 2
        # of 20 deterministic airplane seeds settle 1.49 % above the best (too sure too soon)
        "noise_fraction_prior": 0.05,
        # Planning (see search_planner): the exact DP while a layer holds at most max_states
        # states (as before) and it evaluated at most dp_work steps (every DP plan of the
        # airplane and of 12-task problems stays; an 83-task product's DP of 2 s per episode
        # does not); beyond, the local search with search_work evaluated moves from a cold
        # start, warm_work from the previous plan (on the true costs of the suite's products of
        # 35-111 tasks: 0-0.15 % above the reference in 0.02-0.5 s), and no search while the
        # sampled model moved less than skip_tolerance of the plan's cost. beam_width: the
        # DP's beam, only where the greedy construction finds no start (200: 0.3 s at 111).
        "max_states": 20_000,
        "dp_work": 300_000,
        "beam_width": 200,
        "search_work": 1_000_000,
        "warm_work": 300_000,
        "skip_tolerance": 0.001,
    }

    @classmethod
    def check_hyperparameters(cls, hyperparameters: Mapping[str, Any]) -> None:
        if hyperparameters["rule_prior"] not in RULE_PRIORS:
            raise ConfigurationError(f"model-based: rule_prior must be one of "
                                     f"{list(RULE_PRIORS)}, got {hyperparameters['rule_prior']!r}")
        signal = hyperparameters["time_signal"]
        if signal not in TIME_SIGNALS:
            raise ConfigurationError(f"model-based: time_signal must be one of "
                                     f"{list(TIME_SIGNALS)}, got {signal!r}")

    def _learn(self, budget: int, progress: Progress | None,
               telemetry: Telemetry | None) -> TrainResult:
        episodes, hp, seeds = budget, self.hyperparameters, self.seeds
        env = logged_env(self.env_factory, episodes)
        n = int(env.action_space.n)
        n_setups = _setup_count(env, n)
        belief = _Belief(n, hp, np.random.default_rng(seeds.learner), n_setups)
        reset_seed: int | None = seeds.env
        for _ in range(episodes):
            planned = belief.next_plan()
            observation, info = env.reset(seed=reset_seed)
            reset_seed = None
            sequence: list[int] = []
            step_times: list[float] = []  # the per-step clock, as a cell's controller logs it
            clock = float(info.get("assembly_time", 0.0))
            while True:
                done = _done(observation, n)
                mask = np.asarray(info["action_mask"], dtype=bool)
                belief.observe(done, mask)
                k = len(sequence)
                if planned is not None and k < len(planned) and mask[planned[k]]:
                    action = planned[k]
                else:
                    valid = np.flatnonzero(mask)
                    action = int(valid[belief.rng.integers(valid.size)])
                observation, _, terminated, truncated, info = env.step(action)
                sequence.append(action)
                step_times.append(float(info["assembly_time"]) - clock)
                clock = float(info["assembly_time"])
                belief.values[action] = _held(observation, n, n_setups)
                if terminated or truncated:
                    break
            shown = env.records[-1].sequence if env.records else ()
            if len(shown) == len(sequence):
                belief.ids[sequence] = shown
            scalars: dict[str, float] = {}
            if telemetry is not None:
                scalars = {"train/planned": planned is not None,
                           "train/live_rules": int(belief.rules.live.sum()),
                           "train/rules_held": len(belief.rules.held(HELD, REPORTED))}
                if terminated and belief.time is not None:  # the model's guess, before learning
                    guess = belief.time.predict(sequence)
                    scalars["train/time_error"] = abs(guess - float(info["assembly_time"]))
            if terminated:
                belief.learn(sequence, step_times, bool(info["unwanted"]))
            if progress is not None:
                progress.update(1)
            if telemetry is not None:
                telemetry.episodes(env.records, **scalars)
        policy = belief.policy()
        if not policy.found_wanted:
            warnings.warn(f"model-based: no wanted sequence found in {episodes} episodes (every "
                          "sequence tried was unwanted)", ProblemWarning, stacklevel=3)
        return TrainResult("model-based", policy, env.records, hp, belief=belief.report())
