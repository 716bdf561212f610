"""A person plays the human beside a robot, choosing tasks by key at the terminal."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from hrc_asp.mdp.team import HUMAN, ROBOT
from hrc_asp.output import terminal_safe
from hrc_asp.policies.base import Policy


def _screen(text: str) -> str:
    """A rendered screen with every line made terminal-safe (its line breaks kept)."""
    return "\n".join(terminal_safe(line) for line in text.split("\n"))


def _prompt(env: Any, mask: np.ndarray) -> str:
    team = env.team
    ids = env.problem.task_ids
    choices = [f"{ids[a]} ({team.expected_time(HUMAN, int(a)):.1f} t.u.)"
               for a in np.flatnonzero(mask[:-1])]
    extra = ", w = wait" if mask[-1] else ""
    return f"your task: {', '.join(choices)}{extra}, q = quit > "


def parse_choice(text: str, env: Any, mask: np.ndarray) -> int | str:
    """The action for the typed text, ``"quit"``, or an error message (a ``str``)."""
    text = text.strip().lower()
    if text in ("q", "quit"):
        return "quit"
    if text in ("w", "wait"):
        return env.team.wait if mask[-1] else "you cannot wait now: nothing is in progress"
    try:
        tid = int(text)
    except ValueError:
        return f"type a task id, w or q (got {text!r})"
    index = env.problem.index_of.get(tid)
    if index is None:
        return f"there is no task {tid}"
    if not mask[index]:
        return terminal_safe(env.team.why_invalid(HUMAN, index).removeprefix("human: "))
    return index


def play(env: Any, robot: Policy, seed: int | None = None,
         read: Callable[[str], str] | None = None, write: Callable[[str], Any] = print,
         ) -> dict[str, Any] | None:
    """Run one episode with the person as the human; the final summary, or None if they quit.

    ``env`` is a ``hrc_assembly_v0.parallel_env(render_mode="ansi")``; steps where the human
    is busy or has nothing to start play through without asking; ``robot`` acts on the robot's
    observation vector and mask. ``read`` defaults to :func:`input`.
    """
    read = read if read is not None else input
    observations, _ = env.reset(seed=seed)
    infos: dict[str, Any] = {}
    while env.agents:
        mask = observations[HUMAN]["action_mask"].astype(bool)
        if mask[:-1].any():
            write(_screen(env.render()))
            while True:
                try:
                    choice = parse_choice(read(_prompt(env, mask)), env, mask)
                except EOFError:
                    choice = "quit"
                if choice == "quit":
                    write("stopped; the assembly is not finished")
                    return None
                if isinstance(choice, int):
                    break
                write(choice)
        else:
            choice = env.team.wait
        robot_obs = observations[ROBOT]
        robot_action = robot.act(robot_obs["observation"],
                                 robot_obs["action_mask"].astype(bool))
        observations, _, _, _, infos = env.step({HUMAN: choice, ROBOT: robot_action})
    summary = {**infos[HUMAN], "schedule": env.schedule(), "sequence": env.sequence()}
    write(_screen(env.render()))
    verdict = "UNWANTED" if summary["unwanted"] else "wanted"
    write(f"finished in {summary['makespan']:.1f} t.u.; peak fatigue "
          f"{summary['peak_fatigue']:.2f}; the assembly is {verdict}")
    return summary
