"""Playing the human: the session (state, moves, verdict with its reason, record) and the
terminal around it, driven by a script."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import pytest

import hrc_asp
from hrc_asp.cli import main
from hrc_asp.cli.play import play
from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.errors import InvalidActionError
from hrc_asp.experiments.play import QUIT, PlaySession
from hrc_asp.experiments.recordings import read_recording, validate_recording
from hrc_asp.policies.team import GreedyRobotPolicy


def _first_task_env(preferences, **options):
    """The airplane under ``preferences``, beside a preference-only human unless told."""
    problem = hrc_asp.load_problem("airplane").replace(preferences=preferences)
    options.setdefault("human_model", "preference")
    return hrc_assembly_v0.parallel_env(problem=problem, invalid_action="raise", **options)


def _play_first_moves(session: PlaySession) -> None:
    while not session.over:
        session.choose(session.moves()[0].action)


def test_the_verdict_names_the_preference_rule_that_was_broken():
    # The human starts first at a common start: task 1 (its first move) is at position 1.
    env = _first_task_env((hrc_asp.AdjacentRule(7, 8), hrc_asp.PositionRule(1, 1)))
    ticks = itertools.count()
    session = PlaySession(env, GreedyRobotPolicy(env.problem), seed=0,
                          clock=lambda: float(next(ticks)))
    assert [m.task for m in session.moves()] == [1, 7, 8]
    assert session.moves()[0].name == "task 1" and session.moves()[0].time == 10.0
    _play_first_moves(session)
    verdict = session.verdict()
    assert verdict.finished and verdict.unwanted and verdict.label == "UNWANTED"
    assert verdict.reasons == ("preference rule 2 broken: task 1 at position 1",)
    end = session.events[-1]
    assert end["event"] == "episode_end" and end["verdict"] == "unwanted"
    assert end["reasons"] == ["preference rule 2 broken: task 1 at position 1"]
    assert end["sequence"][0] == 1 and end["makespan"] == env.team.clock


def test_the_verdict_names_the_fatigue_limit_passed():
    env = _first_task_env((), human_model="fatigued", human_options={"fatigue_limit": 0.05})
    session = PlaySession(env, GreedyRobotPolicy(env.problem), seed=0)
    _play_first_moves(session)
    verdict = session.verdict()
    assert verdict.unwanted and len(verdict.reasons) == 1
    assert verdict.reasons[0] == (f"peak fatigue {env.team.peak_fatigue:.3f} passed the limit "
                                  "0.05")


def test_the_record_holds_every_decision_with_its_time_and_both_moves(tmp_path):
    env = _first_task_env((hrc_asp.AdjacentRule(7, 8),))
    ticks = itertools.count()
    session = PlaySession(env, GreedyRobotPolicy(env.problem), seed=0,
                          setting={"robot": "greedy"}, clock=lambda: float(next(ticks)))
    assert session.parse("42") == "there is no task 42"
    session.refuse("42", "there is no task 42")
    with pytest.raises(InvalidActionError, match="waits for unfinished tasks"):
        session.choose(env.problem.index_of[5])
    asked = 0
    while not session.over:
        session.choose(session.moves()[-1].action)  # the last task offered
        asked += 1
    path = session.write_record(tmp_path / "rec.jsonl")
    events = [json.loads(line) for line in path.read_text().splitlines()]
    assert [e["seq"] for e in events] == list(range(len(events)))
    assert events[0]["event"] == "participant" and events[0]["version"] == 1
    assert events[1]["event"] == "episode_start" and events[1]["robot"] == "greedy"
    assert events[1]["rules"] == env.rules.as_dict() and events[1]["episode"] == 0
    refused = {k: v for k, v in events[2].items() if k != "utc"}
    assert refused == {"event": "refused", "seq": 2, "episode": 0, "step": 0, "typed": "42",
                       "reason": "there is no task 42"}
    steps = [e for e in events if e["event"] == "step"]
    assert [e["step"] for e in steps] == list(range(len(steps)))
    assert sum(e["asked"] for e in steps) == asked
    assert all(e["decision"]["robot_plan"] == e["robot"] for e in steps if e["asked"])
    assert all("decision" not in e for e in steps if not e["asked"])
    clocks = [e["clock"] for e in steps]
    assert clocks == sorted(clocks) and clocks[0] == 0.0
    schedule = env.schedule()
    human_moves = [e["human"] for e in steps if e["human"] != "wait"]
    assert human_moves == [tid for tid, _, _ in schedule["human"]]
    robot_moves = [e["robot"] for e in steps if e["robot"] != "wait"]
    assert [tid for tid, _, _ in schedule["robot"]] == [
        t for t in robot_moves if t not in human_moves]  # a lost pick goes to the human
    end = events[-1]
    assert end["event"] == "episode_end" and end["finished"] and end["verdict"] in (
        "wanted", "unwanted")
    assert end["schedule"] == json.loads(json.dumps(schedule))


def test_a_stopped_session_records_that_it_is_not_finished(tmp_path):
    env = _first_task_env(())
    session = PlaySession(env, GreedyRobotPolicy(env.problem), seed=0)
    session.choose(session.moves()[0].action)
    assert session.parse("q") == QUIT
    session.stop()
    assert session.over and session.moves() == [] and session.verdict().label == "not finished"
    events = [json.loads(line) for line in session.record_lines().splitlines()]
    assert [e["event"] for e in events[-2:]] == ["stop", "episode_end"]
    assert events[-1]["verdict"] == "not finished" and not events[-1]["finished"]


def _scripted(answers: list[str], prompts: list[str] | None = None):
    """Typed answers, then always the first task offered (the prompt's first id); the
    prompts asked go to ``prompts``."""
    typed = iter(answers)

    def read(prompt: str) -> str:
        if prompts is not None:
            prompts.append(prompt)
        text = next(typed, "first")
        return prompt.split(": ", 1)[1].split(" ", 1)[0] if text == "first" else text

    return read


def test_the_terminal_shows_names_rules_limit_now_reason_and_optimum(tmp_path, monkeypatch,
                                                                     capsys):
    problem = tmp_path / "p.toml"
    base = hrc_asp.load_problem("airplane")
    problem.write_text(hrc_asp.problem_to_toml(base.replace(
        preferences=(hrc_asp.PositionRule(1, 1),))))
    prompts: list[str] = []
    monkeypatch.setattr("builtins.input", _scripted(["x", "5"], prompts))
    record = tmp_path / "session.jsonl"
    assert main(["play", "--problem", str(problem), "--human-model", "preference",
                 "--record", str(record)]) == 0
    out = capsys.readouterr().out
    assert "    7  task 7  (11 t.u., tool 2, load 0.7, after -; only you can do it)" in out
    assert "rule 1 (position): unwanted if task 1 at position 1" in out
    assert "fatigue limit: none" in out
    assert prompts[0].startswith("your task: 1 (task 1, 10.0 t.u.), 7 (task 7, 11.0 t.u.)")
    assert "^ now 0.0" in out and "type a task id, w or q (got 'x')" in out
    assert "task 5 waits for unfinished tasks" in out
    assert "the assembly is UNWANTED: preference rule 1 broken: task 1 at position 1" in out
    optimum = hrc_asp.solve_team(str(problem), "preference").makespan
    assert f"exact team optimum: {optimum:.2f} t.u., start order " in out
    events = [json.loads(line) for line in record.read_text().splitlines()]
    assert [e["typed"] for e in events if e["event"] == "refused"] == ["x", "5"]
    assert events[-1]["reasons"] == ["preference rule 1 broken: task 1 at position 1"]
    assert events[-1]["optimum"] == optimum and events[1]["human_model"] == "preference"
    assert events[1]["problem"] == str(problem) and events[0]["participant"] == "session"
    assert out.rstrip().endswith(f"record: {record}")
    assert validate_recording(record) == []  # it replays to its schedule and makespan
    (episode,) = read_recording(record).episodes
    assert episode.start["show"] == {"fatigue": True} and episode.decisions


def test_play_records_into_the_default_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("builtins.input", _scripted(["1", "q"]))
    assert main(["play", "--seed", "3"]) == 1  # stopped
    (record,) = (tmp_path / "runs" / "play").glob("play-*-seed3.jsonl")
    events = [json.loads(line) for line in record.read_text().splitlines()]
    assert events[1]["seed"] == 3 and events[-1]["verdict"] == "not finished"
    assert events[0]["plan"][0]["seed"] == 3
    assert f"record: {Path('runs') / 'play' / record.name}" in capsys.readouterr().out


def test_play_records_an_interrupted_session(tmp_path):
    env = _first_task_env(())

    def read(prompt: str) -> str:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        play(env, GreedyRobotPolicy(env.problem), read=read, write=lambda _: None,
             record=tmp_path / "r.jsonl")
    events = [json.loads(line) for line in (tmp_path / "r.jsonl").read_text().splitlines()]
    assert [e["event"] for e in events[-2:]] == ["stop", "episode_end"]
    assert events[-1]["verdict"] == "not finished"


def test_the_robot_moves_first_and_the_human_sees_its_move():
    env = _first_task_env(())
    greedy = GreedyRobotPolicy(env.problem)
    session = PlaySession(env, greedy, seed=0)
    observation = env.action_mask("robot"), env.state()[:env.observation_space("robot")[
        "observation"].shape[0]]
    assert session.robot_plan == greedy.act(observation[1], observation[0])
    planned = env.problem.task_ids[session.robot_plan]
    assert planned in [m.task for m in session.moves()]
    # The human takes the task the robot planned: the robot loses the pick and goes elsewhere.
    session.choose(session.robot_plan)
    first, second = (e for e in session.events if e["event"] == "step")
    assert first["human"] == first["robot"] == planned == first["decision"]["robot_plan"]
    assert first["asked"] and not second["asked"] and second["robot"] not in (planned, "wait")
    assert env.schedule()["human"][0][0] == planned
