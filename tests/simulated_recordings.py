"""Recordings of a simulated human beside the greedy robot, in the recording format (v1).

A small writer for the tests of the fit: each episode is played in
``hrc_assembly_v0.parallel_env``; at every step the robot takes its quickest valid task (the
greedy robot), the human's model chooses where it is asked (idle, with a task to start),
seeing the robot's move, and the step is written with its decision and finished work.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from hrc_asp.envs.hrc_assembly_v0 import parallel_env
from hrc_asp.mdp.agents import HUMAN, ROBOT


def _move(problem: Any, action: int) -> int | str:
    return "wait" if action == problem.n_tasks else problem.task_ids[action]


def _greedy(team: Any) -> int:
    mask = team.action_mask(ROBOT)
    tasks = [a for a in range(team.n_tasks) if mask[a]]
    if not tasks:
        return team.wait
    return min(tasks, key=lambda a: team.nominal_time(ROBOT, a))


def simulate(problem: str, human_model: str, human_options: dict[str, Any], *,
             episodes: int, seed: int, out: Path, participant: str = "sim") -> Path:
    """Write ``episodes`` episodes (seeds ``seed``, ``seed + 1``, ...) to ``out``."""
    env = parallel_env(problem, human_model=human_model, human_options=human_options,
                       invalid_action="raise")
    ids = env.problem.task_ids
    events: list[dict[str, Any]] = [{
        "event": "participant", "format": "hrc-asp-recording", "version": 1,
        "participant": participant, "study": "simulated", "study_sha256": None,
        "secret_sha256": None, "plan": [{"episode": i, "condition": "sim", "problem": problem,
                                          "robot": "greedy", "seed": seed + i}
                                         for i in range(episodes)]}]
    for episode in range(episodes):
        env.reset(seed=seed + episode)
        team = env.team
        events.append({"event": "episode_start", "episode": episode, "condition": "sim",
                       "problem": problem, "problem_sha256": None, "human_model": human_model,
                       "human_options": human_options, "rules": env.rules.as_dict(),
                       "robot": "greedy", "seed": seed + episode, "show": {}})
        reported: set[int] = set()
        step = 0
        while env.agents:
            robot = _greedy(team)
            mask = team.action_mask(HUMAN)
            asked = HUMAN not in team.running and bool(mask[:-1].any())
            event: dict[str, Any] = {"event": "step", "episode": episode, "step": step,
                                     "clock": team.clock, "fatigue": team.human.fatigue,
                                     "asked": asked}
            human = team.wait
            if asked:
                decision = team.decision(robot_plan=robot)
                human = team.human.choose(decision)
                running = team.running.get(ROBOT)
                event["decision"] = {
                    "wall_s": 0.0, "decision_s": 0.0,
                    "done": [ids[a] for a in range(team.n_tasks) if team.done_mask >> a & 1],
                    "started": [ids[a] for a in team.started],
                    "running": {} if running is None else {"robot": {
                        "task": ids[running.action], "start": running.start,
                        "end": running.end}},
                    "robot_plan": _move(env.problem, robot),
                    "options": [{"task": ids[a], "nominal": team.nominal_time(HUMAN, a),
                                 "expected": decision.durations[a]}
                                for a in range(team.n_tasks) if mask[a]],
                    "can_wait": bool(mask[-1])}
            event["human"], event["robot"] = _move(env.problem, human), _move(env.problem, robot)
            env.step({HUMAN: human, ROBOT: robot})
            event["clock_after"] = team.clock
            event["finished"] = [{"agent": w.agent, "task": ids[w.action], "start": w.start,
                                  "end": w.end} for i, w in enumerate(team.works)
                                 if i not in reported and w.end <= team.clock
                                 and not (w.agent in team.running and team.running[w.agent] is w)]
            reported.update(i for i, w in enumerate(team.works) if w.end <= team.clock
                            and not (w.agent in team.running and team.running[w.agent] is w))
            events.append(event)
            step += 1
        events.append({"event": "episode_end", "episode": episode, "finished": team.finished,
                       "makespan": team.clock, "peak_fatigue": team.peak_fatigue})
    path = out / f"{participant}.jsonl"
    path.write_text("".join(json.dumps({**e, "seq": i, "utc": "2026-01-01T00:00:00+00:00"})
                            + "\n" for i, e in enumerate(events)), encoding="utf-8")
    return path
