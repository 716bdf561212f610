"""Running the team study into a folder: every seed not yet complete, then its references, the
exact team optimum and the robot's best response beside the study's human, once per study,
into ``hrc_study.json``."""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hrc_asp.errors import HrcAspError
from hrc_asp.experiments import runner
from hrc_asp.experiments.runner import signature_of
from hrc_asp.experiments.teams.config import OPTIMUM_TIME_LIMIT, HRCStudyConfig
from hrc_asp.experiments.teams.trial import VERSION, HRCTrial
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.problem.io import load_problem, problem_to_dict
from hrc_asp.problem.model import AssemblyProblem

#: Sampled episodes of the robot's best response beside a stochastic human.
REFERENCE_SAMPLES = 20


def is_complete(out: Path, config: HRCStudyConfig, seed: int) -> bool:
    """Whether the seed's trial is on disk, made with ``config``, with the log it recorded."""
    return runner.is_complete(out, config.trial(seed))


def run_seed(trial: HRCTrial, out: Path) -> dict[str, Any]:
    """Train both learners of one seed, evaluate the five teams, write the trial."""
    return runner.run_trial(trial, out)


def run_hrc_study(config: HRCStudyConfig, out: Path, jobs: int | None = None,
                  on_done: Callable[[int, dict[str, Any] | None], None] | None = None,
                  backend: runner.Backend = "local", address: str | None = None,
                  ) -> dict[str, Any]:
    """Run every seed not yet complete in ``out`` (in parallel over ``jobs`` processes).

    ``on_done(seed, record)`` is called after each seed (``record`` is None for a seed that
    was already complete). ``backend`` and ``address``: as for
    :func:`~hrc_asp.experiments.runner.run_trials`.
    """
    def done(trial: HRCTrial, record: dict[str, Any] | None) -> None:
        if on_done is not None:
            on_done(trial.seed, record)

    ran = runner.run_trials(config.trials(), out, jobs, done, run=run_seed, backend=backend,
                            address=address)
    optimum, note = study_optimum(config, out / "hrc_study.json")
    response, response_note = study_best_response(config, out / "hrc_study.json")
    facts = {"config": config.as_dict(), "ran": ran.ran, "jobs": ran.jobs,
             "wall_time_s": ran.wall_time_s, "optimum": optimum, "optimum_note": note,
             "optimum_key": _optimum_key(config), "best_response": response,
             "best_response_note": response_note,
             "best_response_key": _best_response_key(config)}
    runner.write_json(out / "hrc_study.json", facts)
    return facts


def _optimum_key(config: HRCStudyConfig) -> str:
    """Hash of what decides the team optimum (not the seeds, budgets or task-time noise)."""
    return signature_of({"problem": problem_to_dict(load_problem(config.problem)),
                         "human_model": config.human_model,
                         "human_options": config.human_options, "version": VERSION,
                         "time_limit": OPTIMUM_TIME_LIMIT,
                         **config.rules.deterministic().as_dict()})


def _best_response_key(config: HRCStudyConfig) -> str:
    """Hash of what decides the best response: the optimum's, and the sample size."""
    return signature_of({"optimum": _optimum_key(config), "samples": REFERENCE_SAMPLES,
                         "reference": "best response"})


def _previous(previous: Path | None, key_name: str, key: str, names: tuple[str, str],
              ) -> tuple[Any, Any] | None:
    """The reference ``names`` from a study record ``previous`` made with ``key``."""
    if previous is not None and previous.is_file():
        with contextlib.suppress(ValueError, OSError):
            facts = json.loads(previous.read_text())
            if isinstance(facts, dict) and facts.get(key_name) == key:
                return facts.get(names[0]), facts.get(names[1])
    return None


def study_optimum(config: HRCStudyConfig, previous: Path | None = None,
                  ) -> tuple[dict[str, Any] | None, str | None]:
    """The exact team optimum of the study's problem, human model and dynamics (the JSON of
    ``hrc-asp solve --team --json``), or None and why not.

    Computed once per study rather than per seed or per report: it depends on none of the
    seeds, and its search may take up to :data:`OPTIMUM_TIME_LIMIT` s. ``previous`` (the
    study's ``hrc_study.json``) supplies it again when it was made for the same problem, human
    model and dynamics. A human model that draws its parameters anew for each episode has no
    single optimum; one the search cannot take is left out with the search's message.
    """
    found = _previous(previous, "optimum_key", _optimum_key(config), ("optimum", "optimum_note"))
    if found is not None:
        return found
    return team_optimum(load_problem(config.problem), config.human_model, config.human_options,
                        config.rules)


def team_optimum(problem: AssemblyProblem, human_model: str | None,
                 human_options: dict[str, Any], rules: TeamRules,
                 time_limit: float = OPTIMUM_TIME_LIMIT) -> tuple[dict[str, Any] | None,
                                                                   str | None]:
    """The exact team optimum beside one human model under ``rules`` (the JSON of ``hrc-asp
    solve --team --json``), or None and why not (a randomized human, a search that fails or
    finds no wanted assembly within ``time_limit`` seconds)."""
    from hrc_asp.humans import make_human
    from hrc_asp.humans.randomized import RandomizedHuman
    from hrc_asp.solver.team import solve_team

    human = make_human(human_model, problem, **human_options)
    if isinstance(human, RandomizedHuman):
        return None, (f"none: the {human.name} human draws its parameters anew for each "
                      "episode, so no single schedule is optimal")
    try:
        solution = solve_team(problem, human_model, human_options, rules=rules,
                              time_limit=time_limit)
    except HrcAspError as error:
        return None, f"none: {error}"
    if solution.makespan is None:
        return None, ("none: no wanted team assembly exists" if solution.optimal else
                      f"none: no wanted team assembly found within {time_limit:g} s")
    return solution.to_dict(), None


def study_best_response(config: HRCStudyConfig, previous: Path | None = None,
                        ) -> tuple[dict[str, Any] | None, str | None]:
    """The robot's best response beside the study's human (the JSON of ``hrc-asp solve --team
    --robot-only --json``), or None and why not; kept in ``previous`` as the optimum is."""
    found = _previous(previous, "best_response_key", _best_response_key(config),
                      ("best_response", "best_response_note"))
    if found is not None:
        return found
    return best_response(load_problem(config.problem), config.human_model,
                         config.human_options, config.rules)


def best_response(problem: AssemblyProblem, human_model: str | None,
                  human_options: dict[str, Any], rules: TeamRules,
                  time_limit: float = OPTIMUM_TIME_LIMIT, samples: int = REFERENCE_SAMPLES,
                  ) -> tuple[dict[str, Any] | None, str | None]:
    """The robot's best response beside one human model under ``rules`` (deterministic
    times), or None and why not: beside a deterministic human its one episode, beside a
    stochastic one (its choices or parameters drawn) the best non-anticipative robot over
    ``samples`` sampled episodes (seed 0)."""
    from hrc_asp.solver.best_response import StochasticHumanError, solve_best_response

    try:
        try:
            found = solve_best_response(problem, human_model, human_options, rules=rules,
                                        time_limit=time_limit)
        except StochasticHumanError:
            found = solve_best_response(problem, human_model, human_options, rules=rules,
                                        time_limit=time_limit, samples=samples)
    except HrcAspError as error:
        return None, f"none: {error}"
    return found.to_dict(), None
