"""Recordings of a simulated human: a human model plays the person's part in the same play
session, so its recording is in the same format as a person's (its wall-clock times are 0)."""

from __future__ import annotations

import contextlib
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from hrc_asp.envs.hrc_assembly_v0 import parallel_env
from hrc_asp.experiments.play import PlaySession
from hrc_asp.experiments.recordings.format import participant_header
from hrc_asp.experiments.recordings.writer import RecordingWriter
from hrc_asp.experiments.session_robots import session_robot
from hrc_asp.humans.base import HumanModel
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.problem.io import load_problem
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.seeding import spawn_seeds

#: The condition of a simulated recording's episodes.
SIMULATED = "simulated"


@contextlib.contextmanager
def own_choices(human: HumanModel, rng: np.random.Generator) -> Iterator[None]:
    """The human model (and the models it wraps, ``inner``) drawing its choices from ``rng``
    while inside: the environment's generator then draws only what a replay draws (task times
    under stochastic rules), so the recording replays without the model."""
    models, shared = [], []
    model: Any = human
    while isinstance(model, HumanModel):
        models.append(model)
        shared.append(model.rng)
        model.rng = rng
        model = getattr(model, "inner", None)
    try:
        yield
    finally:
        for model, old in zip(models, shared, strict=True):
            model.rng = old


def play_simulated(session: PlaySession, choices: np.random.Generator) -> None:
    """Play ``session`` to its end with its environment's human model as the person: at each
    decision it chooses seeing the robot's move (:attr:`PlaySession.robot_plan`), drawing from
    ``choices``."""
    team = session.team
    while not session.over:
        with own_choices(team.human, choices):
            action = team.simulated_human_action(session.robot_plan)
        session.choose(action)


def simulated_id(human_model: str, seed: int) -> str:
    """A participant id for a simulated human: ``sim-<model>-<seed>`` in the id's letters."""
    name = re.sub(r"[^A-Za-z0-9_-]+", "-", str(human_model)).strip("-") or "human"
    return f"sim-{name}"[:56] + f"-{seed}"


def simulate_recordings(problem: str | AssemblyProblem, human_model: str,
                        human_options: dict[str, Any] | None = None, *, robot: str = "greedy",
                        episodes: int = 50, seed: int = 0, out: str | Path,
                        rules: TeamRules | None = None, participant: str | None = None,
                        robot_options: dict[str, Any] | None = None) -> Path:
    """The recording of ``episodes`` episodes of the simulated ``human_model`` (its body and
    its choices: at each decision it is asked, it chooses seeing the robot's move) beside
    ``robot`` (one robot across the episodes, so a model-based one learns its partner), in
    ``out`` (a ``.jsonl`` file, or a folder for ``<participant>.jsonl``; an existing file is
    replaced). The robot's seed, each episode's and each episode's choice stream are children
    of ``SeedSequence(seed)``."""
    name = problem if isinstance(problem, str) else problem.name
    loaded = load_problem(problem) if isinstance(problem, str) else problem
    rules = TeamRules() if rules is None else rules
    options = dict(human_options or {})
    participant = simulated_id(human_model, seed) if participant is None else participant
    out = Path(out)
    path = out if out.suffix == ".jsonl" else out / f"{participant}.jsonl"
    robot_seed, episode_root, choice_root = spawn_seeds(seed, 3)
    seeds, choice_seeds = spawn_seeds(episode_root, episodes), spawn_seeds(choice_root, episodes)
    plan = [{"episode": i, "condition": SIMULATED, "problem": name, "robot": robot,
             "seed": s} for i, s in enumerate(seeds)]
    path.unlink(missing_ok=True)
    env = parallel_env(loaded, human_model=human_model, human_options=options, rules=rules,
                       invalid_action="raise")
    robot_of = session_robot(robot, env.problem, rules, robot_seed,
                             hyperparameters=robot_options)
    setting = {"problem": name, "human_model": human_model, "human_options": options,
               "robot": robot}
    with RecordingWriter(path, participant_header(participant, "simulated", plan),
                         durable=False) as writer:
        for i, (episode_seed, choice_seed) in enumerate(zip(seeds, choice_seeds, strict=True)):
            session = PlaySession(env, robot_of, seed=episode_seed, setting=setting,
                                  clock=lambda: 0.0, writer=writer, episode=i,
                                  condition=SIMULATED, show={"fatigue": True})
            play_simulated(session, np.random.default_rng(choice_seed))
    return path


__all__ = ["SIMULATED", "own_choices", "play_simulated", "simulate_recordings",
           "simulated_id"]
