"""Replaying a recorded episode: its moves stepped through the team environment it was played
in, to what the team made of them."""

from __future__ import annotations

from typing import Any

from hrc_asp.envs.hrc_assembly_v0 import parallel_env
from hrc_asp.errors import HrcAspError, RecordingError
from hrc_asp.experiments.recordings.format import WAIT_MOVE
from hrc_asp.experiments.recordings.reader import RecordedEpisode
from hrc_asp.mdp.agents import HUMAN, ROBOT
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.problem.io import load_problem
from hrc_asp.problem.model import AssemblyProblem


def _where(episode: RecordedEpisode) -> str:
    return f"participant {episode.participant}, episode {episode.episode}"


def episode_env(episode: RecordedEpisode, problem: AssemblyProblem | None = None) -> Any:
    """The team environment ``episode`` was played in (``invalid_action="raise"``), not yet
    reset; ``problem`` stands in for the recorded name where given."""
    try:
        problem = load_problem(episode.problem) if problem is None else problem
        return parallel_env(problem, human_model=episode.human_model,
                            human_options=dict(episode.human_options),
                            rules=TeamRules(**episode.rules), invalid_action="raise")
    except HrcAspError as error:
        raise RecordingError(f"{_where(episode)}: cannot build its environment: {error}") \
            from None
    except TypeError as error:  # an unknown field of the rules
        raise RecordingError(f"{_where(episode)}: field 'rules': {error}") from None


def move_index(problem: AssemblyProblem, move: Any, where: str) -> int:
    """The action of a recorded move (a task id or ``"wait"``)."""
    if move == WAIT_MOVE:
        return problem.n_tasks
    index = problem.index_of.get(move) if isinstance(move, int) else None
    if index is None or isinstance(move, bool):
        raise RecordingError(f"{where}: there is no task {move!r} in {problem.name}")
    return index


def replay_episode(episode: RecordedEpisode,
                   problem: AssemblyProblem | None = None) -> dict[str, Any]:
    """The recorded moves of ``episode`` stepped through its environment (reset with its
    seed): the team's summary (``schedule``, ``makespan``, ``unwanted``, ``peak_fatigue``,
    ``sequence``, ...) and ``steps``, what each step was in the replay: its ``clock``,
    ``clock_after``, the human's ``fatigue`` before it and whether the human had a choice
    (``asked``). A :class:`RecordingError` names the step whose move is not valid there."""
    env = episode_env(episode, problem)
    problem, team = env.problem, env.team
    env.reset(seed=episode.seed)
    steps = []
    for step in episode.steps:
        where = f"{_where(episode)}, step {step['step']}"
        if not env.agents:
            raise RecordingError(f"{where}: the episode had ended before this step")
        moves = {agent: move_index(problem, step[agent], f"{where}, field {agent!r}")
                 for agent in (HUMAN, ROBOT)}
        replayed = {"clock": team.clock, "fatigue": team.human.fatigue,
                    "asked": bool(team.task_mask(HUMAN))}
        try:
            env.step(moves)
        except HrcAspError as error:
            raise RecordingError(f"{where}: an invalid move: {error}") from None
        steps.append({**replayed, "clock_after": team.clock})
    return {**team.summary(), "steps": steps}


__all__ = ["episode_env", "move_index", "replay_episode"]
