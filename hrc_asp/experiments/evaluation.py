"""Evaluating a saved policy (``hrc-asp evaluate``, and the last line of ``train`` and
``train-hrc``): a single-agent policy's sequence against the best wanted one, a team policy
beside one or more human models with the team study's table.

A single-agent policy (written by ``hrc-asp train``) is run greedily on its problem with
deterministic times (its sequence, time, verdict and gap to the best wanted time of
:func:`~hrc_asp.solver.select.solve_reference`), then for ``episodes`` episodes with stochastic
task times (their mean assembly time). A team policy (``hrc-asp train-hrc``, or a study's
``policies/``) plays ``episodes`` episodes beside each human model, as the HRC study's trained
robot or trained pair does (:mod:`hrc_asp.experiments.teams.trial`: the same episodes for the
same seed), summarized by the study's code over the episodes, with its gap to the exact team
optimum (:func:`~hrc_asp.experiments.teams.run.team_optimum`). Episode ``e`` of seed ``S`` is
seeded ``10000 S + e``, so the same seed gives the same numbers.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hrc_asp.envs import AssemblySequenceEnv
from hrc_asp.envs.hrc_assembly_v0 import parallel_env
from hrc_asp.errors import ConfigurationError, HrcAspError, PolicyFileError, SolverLimitError
from hrc_asp.experiments.cross_play.humans import HumanSpec
from hrc_asp.experiments.teams.config import OPTIMUM_TIME_LIMIT
from hrc_asp.experiments.teams.report import summarize_hrc, summary_table
from hrc_asp.experiments.teams.run import team_optimum
from hrc_asp.experiments.teams.trial import episode_row
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.output import terminal_safe
from hrc_asp.policies import Policy, load_policy, rollout
from hrc_asp.policies.saved import TRAINED_ON, read_policy_json
from hrc_asp.policies.team.evaluate import load_team_policy, play_team_episode
from hrc_asp.problem.io import load_problem
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.solver.select import solve_reference

#: Beside a single-agent policy that ``train`` saved: the options of its environment.
ENVIRONMENT_FILE = "environment.json"
#: Beside a policy that ``train`` or ``train-hrc`` saved: the problem it was trained on.
PROBLEM_FILE = "problem.toml"
#: Evaluation episodes when none are asked for (the HRC study's default).
DEFAULT_EPISODES = 20


def episode_seed(seed: int, episode: int) -> int:
    """The environment seed of an evaluation episode (the HRC study's)."""
    return 10_000 * seed + episode


def is_team_policy(folder: str | Path) -> bool:
    """Whether ``folder`` holds a human-robot policy (its ``trained_on`` names a mode); a
    folder that is no saved policy raises :class:`~hrc_asp.errors.PolicyFileError`."""
    trained_on = read_policy_json(Path(folder)).get(TRAINED_ON) or {}
    return trained_on.get("mode") is not None


# ----------------------------------------------------------------------------- single agent


@dataclass
class SingleAgent:
    """A saved single-agent policy with the problem it acts on and its environment options."""

    folder: Path
    policy: Policy
    problem: AssemblyProblem
    observe_history: bool

    def env(self, stochastic: bool = False) -> AssemblySequenceEnv:
        """The environment the policy acts in (invalid actions penalized, as in training)."""
        return AssemblySequenceEnv(self.problem, stochastic=stochastic,
                                   invalid_action="penalize",
                                   observe_history=self.observe_history)

    def rollout(self, stochastic: bool = False, seed: int = 0) -> dict[str, Any]:
        """One greedy episode's final info with its ``sequence``; a policy that cannot act on
        the problem raises :class:`~hrc_asp.errors.PolicyFileError` saying so."""
        try:
            return rollout(self.policy, self.env(stochastic), seed=seed)
        except HrcAspError as exc:
            text = terminal_safe(" ".join(str(exc).split()))
            raise PolicyFileError(f"{self.folder}: the policy does not fit "
                                  f"{self.problem.source}: "
                                  f"{text.removeprefix(f'{terminal_safe(self.folder)}: ')}"
                                  ) from None


def load_single_agent(folder: str | Path, problem: str | Path | None = None) -> SingleAgent:
    """The single-agent policy saved in ``folder`` (by ``hrc-asp train``), on ``problem``
    (default: the one saved beside it), checked to fit it.

    A broken folder, a team policy, a malformed ``environment.json`` or a problem of other
    spaces than the policy's raises :class:`~hrc_asp.errors.PolicyFileError` naming it; a bad
    problem file raises its own :class:`~hrc_asp.errors.ProblemError`.
    """
    folder = Path(folder)
    policy = load_policy(folder)
    if (policy.trained_on or {}).get("mode") is not None:
        raise PolicyFileError(f"{folder}: a human-robot policy, not a single-agent one; play "
                              "beside it with 'hrc-asp play --robot' or evaluate it with "
                              "'hrc-asp evaluate'")
    loaded = load_problem(problem or folder / PROBLEM_FILE)
    environment = folder / ENVIRONMENT_FILE
    try:
        options = json.loads(environment.read_text()) if environment.is_file() else {}
        history = bool(options.get("observe_history", False))
    except (ValueError, AttributeError):  # not JSON, or JSON but not an object
        raise PolicyFileError(f"{environment}: not a JSON object of environment options"
                              ) from None
    agent = SingleAgent(folder, policy, loaded, history)
    env = agent.env()
    unfit = f"{folder}: the policy does not fit {loaded.source}"
    saved = folder / PROBLEM_FILE  # what 'train' saved: the problem the policy learned on
    if problem is not None and saved.is_file():
        trained = AssemblySequenceEnv(load_problem(saved), observe_history=history)
        for kind in ("observation", "action"):
            want, got = getattr(trained, f"{kind}_space"), getattr(env, f"{kind}_space")
            if want != got:
                raise PolicyFileError(f"{unfit}: it was trained with the {kind} space {want}, "
                                      f"the problem has {got}")
    try:
        policy.check_spaces(env.observation_space, env.action_space)
    except HrcAspError as exc:
        text = terminal_safe(" ".join(str(exc).split()))
        raise PolicyFileError(f"{unfit}: {text.removeprefix(f'{terminal_safe(folder)}: ')}"
                              ) from None
    return agent


@dataclass
class SingleAgentEvaluation:
    """A single-agent policy's greedy sequence and its stochastic episodes."""

    folder: Path
    algorithm: str
    problem: str
    finished: bool
    sequence: list[int]
    time: float
    unwanted: bool
    best_wanted: float | None  # the reference's time (None: none found)
    best_proven: bool
    episodes: int
    seed: int
    stochastic_times: list[float] = field(default_factory=list)
    stochastic_unwanted: int = 0
    stochastic_finished: int = 0

    @property
    def gap(self) -> float | None:
        """The deterministic time minus the best wanted time (None without either)."""
        if not self.finished or self.best_wanted is None:
            return None
        return self.time - self.best_wanted

    def to_dict(self) -> dict[str, Any]:
        """The evaluation as JSON data."""
        times = self.stochastic_times
        return {"policy": str(self.folder), "kind": "single-agent",
                "algorithm": self.algorithm, "problem": self.problem,
                "finished": self.finished, "sequence": self.sequence, "time": self.time,
                "unwanted": self.unwanted, "best_wanted_time": self.best_wanted,
                "best_wanted_proven": self.best_proven, "gap": self.gap,
                "episodes": self.episodes, "seed": self.seed,
                "stochastic_mean_time": float(np.mean(times)) if times else None,
                "stochastic_std_time": float(np.std(times)) if times else None,
                "stochastic_unwanted_rate": self.stochastic_unwanted / self.episodes,
                "stochastic_finished_rate": self.stochastic_finished / self.episodes}

    def _optimum_text(self) -> str:
        if self.best_wanted is None:
            return "no best wanted time known"
        proof = "" if self.best_proven else " (not proven optimal)"
        gap = self.gap
        if gap is None:
            return f"best wanted {self.best_wanted:g} t.u.{proof}"
        share = f" ({100 * gap / self.best_wanted:.2f} %)" if self.best_wanted > 0 else ""
        return f"gap {gap:.2f} t.u.{share} to the best wanted {self.best_wanted:g} t.u.{proof}"

    def _stochastic_text(self) -> str:
        data = self.to_dict()
        if not self.stochastic_times:
            return f"no stochastic episode of {self.episodes} finished"
        return (f"mean {data['stochastic_mean_time']:.2f} ± {data['stochastic_std_time']:.2f} "
                f"t.u. over {self.episodes} stochastic episodes (seed {self.seed}), unwanted "
                f"{data['stochastic_unwanted_rate']:.2f}, finished "
                f"{data['stochastic_finished_rate']:.2f}")

    def lines(self) -> list[str]:
        """The evaluation as lines of text."""
        head = f"{terminal_safe(self.folder)}: {self.algorithm} policy on " \
               f"{terminal_safe(self.problem)}"
        if not self.finished:
            return [head, f"sequence    did not finish the assembly (did "
                          f"{' '.join(map(str, self.sequence))})"]
        verdict = "unwanted" if self.unwanted else "wanted"
        return [head,
                f"sequence    {' '.join(map(str, self.sequence))} ({verdict})",
                f"time        {self.time:g} t.u. (deterministic); {self._optimum_text()}",
                f"stochastic  {self._stochastic_text()}"]

    def line(self) -> str:
        """The evaluation in one line (the last line of ``hrc-asp train``)."""
        if not self.finished:
            return "evaluation: the greedy policy does not finish the assembly"
        verdict = "unwanted" if self.unwanted else "wanted"
        return (f"evaluation: {self.time:g} t.u. ({verdict}), {self._optimum_text()}; "
                f"{self._stochastic_text()}")


def evaluate_single_agent(agent: SingleAgent, episodes: int = DEFAULT_EPISODES,
                          seed: int = 0) -> SingleAgentEvaluation:
    """The greedy sequence of ``agent`` with deterministic times, and ``episodes`` episodes
    with stochastic ones (see the module docstring)."""
    info = agent.rollout()
    try:
        reference = solve_reference(agent.problem, time_limit=OPTIMUM_TIME_LIMIT, seed=seed)
        best, proven = reference.time, reference.optimal
    except SolverLimitError:
        best, proven = None, False
    result = SingleAgentEvaluation(
        folder=agent.folder, algorithm=agent.policy.algorithm, problem=agent.problem.name,
        finished=bool(info["finished"]), sequence=list(info["sequence"]),
        time=float(info["deterministic_time"]), unwanted=bool(info["unwanted"]),
        best_wanted=None if best is None else float(best), best_proven=bool(proven),
        episodes=episodes, seed=seed)
    for episode in range(episodes):
        drawn = agent.rollout(stochastic=True, seed=episode_seed(seed, episode))
        if drawn["finished"]:
            result.stochastic_finished += 1
            result.stochastic_times.append(float(drawn["assembly_time"]))
            result.stochastic_unwanted += bool(drawn["unwanted"])
    return result


# ----------------------------------------------------------------------------- team


@dataclass
class TeamEvaluation:
    """A team policy's episodes beside each human model: the study's summary, one entry per
    human (its ``human`` label, ``optimum`` and ``optimum_note`` added)."""

    folder: Path
    mode: str
    problem: str
    rules: TeamRules
    episodes: int
    seed: int
    table: list[dict[str, Any]]

    @property
    def team(self) -> str:
        """The study's name of the team the policy makes (trained robot or trained pair)."""
        return f"trained {self.mode}"

    def to_dict(self) -> dict[str, Any]:
        """The evaluation as JSON data."""
        rows = [{key: float(v) if isinstance(v, np.floating) else v for key, v in r.items()}
                for r in self.table]
        return {"policy": str(self.folder), "kind": self.mode, "team": self.team,
                "problem": self.problem, "rules": self.rules.as_dict(),
                "episodes": self.episodes, "seed": self.seed, "humans": rows}

    def lines(self) -> list[str]:
        """The evaluation as text: what was run, each human's optimum, the study's table."""
        lines = [f"{terminal_safe(self.folder)}: {self.team} on {terminal_safe(self.problem)}, "
                 f"{self.episodes} episodes from seed {self.seed} "
                 f"({'stochastic' if self.rules.stochastic else 'deterministic'} task times); "
                 "mean ± std over the episodes",
                 self.rules.description().replace("**", "")]
        for r in self.table:
            optimum = r["optimum"]
            found = r["optimum_note"] if optimum is None else (
                f"{optimum['makespan']:.2f} t.u." + ("" if optimum["optimal"] else
                                                     " (not proven optimal)"))
            lines.append(f"exact team optimum beside {r['human']}: {found}")
        lines += ["", *summary_table(self.table, gap=any("gap" in r for r in self.table),
                                     heading="human model", label="human")]
        return lines

    def line(self) -> str:
        """The first human's row in one line (the last line of ``hrc-asp train-hrc``)."""
        r = self.table[0]
        gap = f", gap {r['gap']:.2f} t.u. to the optimum" if "gap" in r else ""
        return (f"evaluation beside {r['human']} ({self.episodes} episodes, seed {self.seed}): "
                f"makespan {r['makespan']:.2f} ± {r['makespan_std']:.2f} t.u.{gap}, unwanted "
                f"{r['unwanted']:.2f}, peak fatigue {r['peak_fatigue']:.3f}")


def _trained_human(policy: Policy) -> tuple[str | None, dict[str, Any]]:
    """The human model (None: the problem's own) and options the team policy was trained
    beside."""
    facts = policy.trained_on or {}
    model, options = facts.get("human_model"), facts.get("human_options") or {}
    if not (model is None or isinstance(model, str)) or not isinstance(options, dict):
        raise PolicyFileError(f"{policy.source}: 'trained_on' does not name a human model "
                              "and its options")
    return model, options


def evaluate_team_policy(folder: str | Path, humans: Sequence[HumanSpec | str] = (),
                         episodes: int = DEFAULT_EPISODES, seed: int = 0,
                         problem: str | Path | None = None) -> TeamEvaluation:
    """The team policy of ``folder`` beside each of ``humans`` (default: the human it was
    trained beside) on ``problem`` (default: the one it was trained on), under the rules it
    was trained with (see the module docstring)."""
    folder = Path(folder)
    policy = load_team_policy(folder)
    facts = policy.trained_on or {}
    mode = facts["mode"]  # robot or pair: load_team_policy checked it
    saved = folder / PROBLEM_FILE  # what 'train-hrc' saved beside it
    where = problem if problem is not None else saved if saved.is_file() else facts.get("problem")
    if not isinstance(where, str | Path):
        raise PolicyFileError(f"{folder}: 'trained_on' names no problem; give --problem")
    loaded = load_problem(where)
    rules = TeamRules.from_dict(facts)
    specs = [HumanSpec.coerce(h) for h in humans]
    for spec in specs:
        spec.check(loaded)  # every human, before any episode
    given = [(spec.model, spec.kwargs, spec.label) for spec in specs]
    table = []
    for model, options, label in given or [(*_trained_human(policy), None)]:
        env = parallel_env(problem=loaded, invalid_action="raise", human_model=model,
                           human_options=options, rules=rules)
        policy.check_spaces(env.observation_space("robot")["observation"],
                            env.action_space("robot"))
        rows = []
        for episode in range(episodes):
            summary = play_team_episode(env, policy, policy if mode == "pair" else None,
                                        episode_seed(seed, episode))
            rows.append(episode_row(f"trained {mode}", seed, episode,
                                    {**summary, "fatigue_limit": env.team.human.fatigue_limit}))
        optimum, note = team_optimum(loaded, model, options, rules, OPTIMUM_TIME_LIMIT)
        (entry,) = summarize_hrc(rows, None if optimum is None else float(optimum["makespan"]),
                                 by="episode")
        if label is None:  # the trained-on human, named as a spec would name it
            label = HumanSpec(model or env.team.human.name, tuple(options.items())).label
        table.append({"human": terminal_safe(label), **entry, "optimum": optimum,
                      "optimum_note": note})
    return TeamEvaluation(folder, mode, loaded.name, rules, episodes, seed, table)


def evaluate_policy(folder: str | Path, humans: Sequence[HumanSpec | str] = (),
                    episodes: int = DEFAULT_EPISODES, seed: int = 0,
                    problem: str | Path | None = None,
                    ) -> SingleAgentEvaluation | TeamEvaluation:
    """Evaluate the policy saved in ``folder``, single-agent or team (see the module
    docstring); human models apply to a team policy only."""
    if is_team_policy(folder):
        return evaluate_team_policy(folder, humans, episodes, seed, problem)
    if humans:
        raise ConfigurationError(f"{folder}: a single-agent policy has no human beside it "
                                 "(human models apply to team policies only)")
    return evaluate_single_agent(load_single_agent(folder, problem), episodes, seed)


__all__ = ["DEFAULT_EPISODES", "ENVIRONMENT_FILE", "PROBLEM_FILE", "SingleAgent",
           "SingleAgentEvaluation", "TeamEvaluation", "episode_seed", "evaluate_policy",
           "evaluate_single_agent", "evaluate_team_policy", "is_team_policy",
           "load_single_agent"]
