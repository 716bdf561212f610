"""Recordings as a dataset: the v1 format written and read back, a torn tail, malformed files,
the replay and validation of simulated recordings, a session resumed from its recording, and
the model-based robot learning its partner across episodes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.errors import HrcAspError, RecordingError
from hrc_asp.experiments.play import PlaySession, replay_robot
from hrc_asp.experiments.recordings import (
    FORMAT,
    VERSION,
    RecordingWriter,
    participant_header,
    read_recording,
    read_recordings,
    replay_episode,
    simulate_recordings,
    validate_recording,
)
from hrc_asp.experiments.recordings import format as reference
from hrc_asp.experiments.recordings.simulate import play_simulated
from hrc_asp.experiments.session_robots import ModelBasedRobot, session_robot
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.policies.team.ppo import RobotPPO
from hrc_asp.problem.io import load_problem

HUMAN = "boltzmann-fatigued"
OPTIONS = {"beta": 0.4, "fatigue_rate": 0.03}
#: A small model-based robot (quick; its posterior still learns).
SMALL = {"particles": 40, "partners": 2}


def _lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def _rewrite(path: Path, events: list[dict]) -> None:
    path.write_text("".join(json.dumps(e) + "\n" for e in events))


def _plan(episodes: int = 1, robot: str = "greedy") -> list[dict]:
    return [{"episode": i, "condition": "c", "problem": "airplane", "robot": robot,
             "seed": i} for i in range(episodes)]


@pytest.fixture(scope="module")
def simulated(tmp_path_factory) -> Path:
    """Five episodes of the Boltzmann-fatigued human beside the greedy robot."""
    out = tmp_path_factory.mktemp("sim")
    return simulate_recordings("airplane", HUMAN, OPTIONS, episodes=5, seed=3, out=out)


def test_a_written_recording_reads_back_event_for_event(tmp_path):
    path = tmp_path / "p1.jsonl"
    env = hrc_assembly_v0.parallel_env("airplane", human_model=HUMAN, human_options=OPTIONS,
                                       invalid_action="raise")
    with RecordingWriter(path, participant_header("p1", "study", _plan())) as writer:
        session = PlaySession(env, session_robot("greedy", env.problem), seed=0,
                              writer=writer, setting={"problem": "airplane"}, condition="c")
        session.refuse("x", "type a task id")
        play_simulated(session, np.random.default_rng(0))
    recording = read_recording(path)
    assert recording.events == (writer.header, *session.events)
    assert recording.events == tuple(_lines(path))
    assert recording.header["format"] == FORMAT and recording.header["version"] == VERSION
    assert recording.participant == "p1" and not recording.torn_tail
    (episode,) = recording.episodes
    assert episode.finished and episode.condition == "c" and episode.problem == "airplane"
    assert episode.human_model == HUMAN and episode.human_options["beta"] == 0.4
    assert [s["step"] for s in episode.steps] == list(range(len(episode.steps)))
    assert episode.decisions and all(s["asked"] for s in episode.decisions)
    decision = episode.decisions[0]["decision"]
    assert decision["robot_plan"] == episode.decisions[0]["robot"]
    assert [o["task"] for o in decision["options"]] == [1, 7, 8]
    assert episode.end["schedule"] == json.loads(json.dumps(env.schedule()))
    assert [e["event"] for e in episode.events].count("refused") == 1
    assert read_recordings([tmp_path]) == [recording]


def test_a_torn_tail_is_ignored_and_a_reopened_writer_cuts_it_and_goes_on(tmp_path):
    path = tmp_path / "p.jsonl"
    with RecordingWriter(path, participant_header("p", "study", _plan())) as writer:
        writer.write({"event": "consent"})
    whole = path.read_bytes()
    with path.open("ab") as file:  # a process killed while writing a line
        file.write(b'{"event": "episode_start", "seq": 2, "utc": "2026-')
    recording = read_recording(path)
    assert recording.torn_tail and len(recording.events) == 2
    notes: list[str] = []
    assert validate_recording(path, notes=notes) == []
    assert notes == [f"{path}:3: a torn last line (an interrupted write), ignored"]
    writer = RecordingWriter(path, participant_header("p", "study", _plan()))
    assert writer.next_seq == 2 and path.read_bytes() == whole
    with pytest.raises(RecordingError, match="another writer has it open"):
        RecordingWriter(path)  # two writers would interleave their seq
    writer.write({"event": "consent"})
    writer.close()
    recording = read_recording(path)
    assert not recording.torn_tail and [e["seq"] for e in recording.events] == [0, 1, 2]
    with pytest.raises(RecordingError, match="participant 'p', not 'q'"):
        RecordingWriter(path, participant_header("q", "study", _plan()))


def test_a_writer_refuses_a_file_that_is_not_a_recording_and_a_new_file_without_header(
        tmp_path):
    other = tmp_path / "other.jsonl"
    other.write_text('{"event": "start", "problem": "airplane"}\n')
    with pytest.raises(RecordingError, match=r"other\.jsonl:1: field 'event': unknown "
                                             r"event kind 'start'"):
        RecordingWriter(other)
    assert other.read_text() == '{"event": "start", "problem": "airplane"}\n'
    with pytest.raises(RecordingError, match="needs its participant header"):
        RecordingWriter(tmp_path / "new.jsonl")
    writer = RecordingWriter(tmp_path / "w.jsonl", participant_header("w", "s", []))
    with pytest.raises(RecordingError, match=r"w\.jsonl:2: stop event: missing field "
                                             r"'episode'"):
        writer.write({"event": "stop"})
    with pytest.raises(RecordingError, match=r"w\.jsonl:2: stop event: field 'episode' is 0, "
                                             r"but no episode is open"):
        writer.write({"event": "stop", "episode": 0})
    with pytest.raises(RecordingError, match="cannot write a 'consent' event as JSON"):
        writer.write({"event": "consent", "at": float("nan")})
    writer.close()
    assert writer.next_seq == 1 and len(_lines(tmp_path / "w.jsonl")) == 1


@pytest.mark.parametrize(("edit", "message"), [
    (lambda e: e.__setitem__(2, "{not json"), r"p\.jsonl:3: malformed JSON"),
    (lambda e: e[2].__setitem__("seq", 7), r"p\.jsonl:3: step event: field 'seq' is 7, "
                                            r"expected 2 \(a gap or a repeat\)"),
    (lambda e: e[2].__setitem__("event", "jump"), r"p\.jsonl:3: field 'event': unknown "
                                                   r"event kind 'jump'"),
    (lambda e: e[2].pop("clock"), r"p\.jsonl:3: step event: missing field 'clock'"),
    (lambda e: e[2]["decision"].pop("options"), r"p\.jsonl:3: step event: missing field "
                                                 r"'decision\.options'"),
    (lambda e: e[2].__setitem__("step", 4), r"p\.jsonl:3: step event: field 'step' is 4, "
                                             r"expected 0"),
    (lambda e: e[2].__setitem__("human", "left"), r"p\.jsonl:3: step event: field 'human' "
                                                   r"must be a task id or 'wait'"),
    (lambda e: e[0].__setitem__("version", 2), r"p\.jsonl:1: field 'version' is 2; this "
                                                r"library reads version 1"),
    (lambda e: e[0].__setitem__("participant", "a b"), r"p\.jsonl:1: participant event: "
                                                        r"field 'participant' must be"),
    (lambda e: e.insert(1, dict(e[0], seq=1)), r"p\.jsonl:2: the first event must be the "
                                                r"'participant' header, and only the first"),
])
def test_a_malformed_recording_names_its_line_and_field(simulated, tmp_path, edit, message):
    events = _lines(simulated)[:12]
    edit(events)
    path = tmp_path / "p.jsonl"
    path.write_text("".join((e if isinstance(e, str) else json.dumps(e)) + "\n"
                            for e in events))
    with pytest.raises(RecordingError, match=message) as caught:
        read_recording(path)
    assert isinstance(caught.value, HrcAspError) and isinstance(caught.value, ValueError)
    assert validate_recording(path) == [str(caught.value)]


def test_each_episode_of_a_simulated_recording_replays_to_its_schedule_and_makespan(
        simulated):
    recording = read_recording(simulated)
    assert recording.header["secret_sha256"] is None and len(recording.episodes) == 5
    assert [e["seed"] for e in recording.header["plan"]] == [e.seed for e in
                                                             recording.episodes]
    makespans = set()
    for episode in recording.episodes:
        assert episode.finished and episode.decisions
        assert all(s["decision"]["wall_s"] == 0.0 for s in episode.decisions)
        replay = replay_episode(episode)
        assert json.loads(json.dumps(replay["schedule"])) == episode.end["schedule"]
        assert replay["makespan"] == episode.end["makespan"]
        assert replay["steps"] == [{k: s[k] for k in ("clock", "fatigue", "asked",
                                                      "clock_after")} for s in episode.steps]
        makespans.add(episode.end["makespan"])
    assert len(makespans) > 1  # the Boltzmann human chose differently across episodes
    assert validate_recording(simulated) == []


def test_a_simulated_recording_under_stochastic_times_replays_too(tmp_path):
    rules = TeamRules(stochastic=True)
    path = simulate_recordings("airplane", HUMAN, OPTIONS, episodes=3, seed=5, out=tmp_path,
                               rules=rules)
    assert validate_recording(path) == []
    assert read_recording(path).episodes[0].rules == rules.as_dict()


def test_validate_finds_a_tampered_makespan_move_and_problem(simulated, tmp_path):
    events = _lines(simulated)
    path = tmp_path / "t.jsonl"
    ends = [e for e in events if e["event"] == "episode_end"]
    ends[1]["makespan"] += 1.0
    _rewrite(path, events)
    (problem,) = validate_recording(path)
    assert problem.startswith(f"{path}: episode 1: episode_end field 'makespan' is ")

    events = _lines(simulated)
    step = next(e for e in events if e["event"] == "step" and e["episode"] == 2
                and e["asked"] and len(e["decision"]["options"]) > 1)
    other = next(o["task"] for o in step["decision"]["options"] if o["task"] != step["human"])
    step["human"] = other
    _rewrite(path, events)
    found = validate_recording(path)
    assert found and all(f.startswith(f"{path}: episode 2") or "episode 2, step" in f
                         for f in found)

    events = _lines(simulated)
    step = next(e for e in events if e["event"] == "step" and e["episode"] == 4
                and e["step"] == 2)
    step["fatigue"] += 0.01
    _rewrite(path, events)
    assert validate_recording(path) == [
        f"{path}: episode 4, step 2: field 'fatigue' is {step['fatigue']!r}, the replay's "
        f"{step['fatigue'] - 0.01!r}"]

    events = _lines(simulated)
    next(e for e in events if e["event"] == "episode_start")["problem_sha256"] = "0" * 64
    _rewrite(path, events)
    assert validate_recording(path) == [
        f"{path}: episode 0: field 'problem_sha256': 'airplane' is not the problem it was "
        "played on (its sha256 differs)"]

    events = _lines(simulated)
    events[0]["plan"][3]["seed"] += 1
    _rewrite(path, events)
    assert validate_recording(path) == [
        f"{path}: episode 3: field 'seed' is {events[0]['plan'][3]['seed'] - 1}, the plan says "
        f"{events[0]['plan'][3]['seed']}"]


def _session(robot_spec: str, path: Path, robot_seed: int = 7, writer_header: bool = True):
    env = hrc_assembly_v0.parallel_env("airplane", human_model=HUMAN, human_options=OPTIONS,
                                       invalid_action="raise")
    robot = session_robot(robot_spec, env.problem, env.rules, robot_seed,
                          hyperparameters=SMALL if robot_spec == "model-based" else None)
    header = participant_header("p", "s", _plan(1, robot_spec)) if writer_header else None
    return env, robot, RecordingWriter(path, header)


def plain(event: dict) -> dict:
    """An event without its place and time in the file."""
    return {k: v for k, v in event.items() if k not in ("seq", "utc")}


def _start(env, robot, writer, robot_spec: str) -> PlaySession:
    return PlaySession(env, robot, seed=0, writer=writer, condition="c", clock=lambda: 0.0,
                       setting={"problem": "airplane", "robot": robot_spec})


@pytest.mark.parametrize("robot_spec", ["random", "model-based"])
def test_a_resumed_episode_goes_on_to_the_end_of_an_uninterrupted_one(tmp_path, robot_spec):
    whole = tmp_path / "whole.jsonl"
    env, robot, writer = _session(robot_spec, whole)
    session = _start(env, robot, writer, robot_spec)
    play_simulated(session, np.random.default_rng(1))
    writer.close()
    (played,) = read_recording(whole).episodes
    moves = [env.problem.index_of.get(s["human"], env.problem.n_tasks)
             for s in played.decisions]
    assert len(moves) >= 4

    cut = tmp_path / "cut.jsonl"
    env, robot, writer = _session(robot_spec, cut)
    session = _start(env, robot, writer, robot_spec)
    for move in moves[:3]:
        session.choose(move)
    writer.close()  # the process is killed here, mid-write of the next event
    with cut.open("ab") as file:
        file.write(b'{"event": "step", "seq": 99')
    (unfinished,) = read_recording(cut).episodes
    assert not unfinished.ended

    env, robot, writer = _session(robot_spec, cut, writer_header=False)
    resumed = PlaySession.resume(env, robot, unfinished, writer, clock=lambda: 0.0)
    assert resumed.robot_plan is not None and not resumed.over
    for move in moves[3:]:
        resumed.choose(move)
    writer.close()
    assert resumed.over and validate_recording(cut) == []
    assert validate_recording(whole) == []
    (episode,) = read_recording(cut).episodes
    kinds = [e["event"] for e in episode.events]
    assert kinds.count("resume") == 1 and kinds[-1] == "episode_end"

    assert [plain(s) for s in episode.steps] == [plain(s) for s in played.steps]
    assert plain(episode.end) == plain(played.end)

    # An episode whose last step was written, but not its end, gets its end.
    lost = tmp_path / "lost.jsonl"
    lost.write_text("".join(whole.read_text().splitlines(keepends=True)[:-1]))
    env, robot, writer = _session(robot_spec, lost, writer_header=False)
    (episode,) = read_recording(lost).episodes
    assert PlaySession.resume(env, robot, episode, writer).over
    writer.close()
    (episode,) = read_recording(lost).episodes
    assert [e["event"] for e in episode.events][-2:] == ["resume", "episode_end"]
    assert plain(episode.end) == plain(played.end)

    # An episode left (stop) whose episode_end was lost only gets its end.
    left = tmp_path / "left.jsonl"
    env, robot, writer = _session(robot_spec, left)
    session = _start(env, robot, writer, robot_spec)
    session.choose(moves[0])
    writer.write({"event": "stop", "episode": 0})
    writer.close()
    env, robot, writer = _session(robot_spec, left, writer_header=False)
    (episode,) = read_recording(left).episodes
    assert PlaySession.resume(env, robot, episode, writer).over
    writer.close()
    (episode,) = read_recording(left).episodes
    assert [e["event"] for e in episode.events][-2:] == ["stop", "episode_end"]
    assert episode.end["verdict"] == "not finished" and validate_recording(left) == []

    # A robot that does not make the recorded moves cannot resume the episode.
    env, robot, writer = _session("random", tmp_path / "other.jsonl", robot_seed=8)
    with pytest.raises(RecordingError, match=r"episode 0, step .*: the robot moves .*, "
                                             r"but the recording says"):
        PlaySession.resume(env, robot, unfinished, None)
    # Nor in an environment other than its own.
    other_env = hrc_assembly_v0.parallel_env("airplane", human_model=HUMAN,
                                             human_options=OPTIONS, invalid_action="raise",
                                             rules=TeamRules(conflict_rule="wait"))
    with pytest.raises(RecordingError, match="the environment is not the one it was played in"):
        PlaySession.resume(other_env, robot, unfinished, None)
    # Nor is an ended episode resumed.
    with pytest.raises(RecordingError, match="the episode has ended"):
        PlaySession.resume(env, robot, played, writer)


def test_the_model_based_robot_learns_its_partner_across_episodes_deterministically(
        tmp_path):
    env = hrc_assembly_v0.parallel_env("airplane", human_model=HUMAN, human_options=OPTIONS,
                                       invalid_action="raise")
    prior = session_robot("model-based", env.problem, env.rules, 4, hyperparameters=SMALL)
    robot = session_robot("model-based", env.problem, env.rules, 4, hyperparameters=SMALL)
    assert isinstance(robot, ModelBasedRobot)
    path = tmp_path / "p.jsonl"
    with RecordingWriter(path, participant_header("p", "s", _plan(3, "model-based"))) as writer:
        for i in range(3):
            session = PlaySession(env, robot, seed=i, writer=writer, episode=i, condition="c",
                                  setting={"problem": "airplane", "robot": "model-based"})
            play_simulated(session, np.random.default_rng(i))
    assert robot.belief()["mean"] != prior.belief()["mean"]
    assert not np.allclose(robot.policy.posterior.weights, prior.policy.posterior.weights)
    # Replayed through the participant's episodes in order, a new robot is where it was.
    again = session_robot("model-based", env.problem, env.rules, 4, hyperparameters=SMALL)
    replay_robot(again, read_recording(path).episodes)
    assert again.belief() == robot.belief()
    # Two simulations of one seed write the same recording.
    paths = [simulate_recordings("airplane", HUMAN, OPTIONS, robot="model-based", episodes=3,
                                 seed=4, out=tmp_path / f"run{run}.jsonl", robot_options=SMALL)
             for run in (0, 1)]

    def untimed(path):
        return [{k: v for k, v in e.items() if k != "utc"} for e in _lines(path)]

    assert untimed(paths[0]) == untimed(paths[1])
    assert validate_recording(paths[0]) == []


def test_a_saved_team_policy_is_a_session_robot(tmp_path):
    robot = RobotPPO("airplane", seed=0, n_steps=32, batch_size=32, n_epochs=1).learn(steps=64)
    folder = robot.policy.save(tmp_path / "robot",
                               trained_on={"problem": "airplane", **robot.policy.trained_on})
    path = simulate_recordings("airplane", HUMAN, OPTIONS, robot=str(folder), episodes=2,
                               seed=0, out=tmp_path)
    assert validate_recording(path) == []
    assert {e.robot for e in read_recording(path).episodes} == {str(folder)}
    with pytest.raises(HrcAspError, match="not a saved HRC policy"):
        session_robot(str(tmp_path / "nothing"), load_problem("airplane"))


def test_the_format_reference_documents_every_kind_and_field():
    page = (Path(__file__).parents[1] / "docs" / "recordings-format.md").read_text()
    for text in (reference.__doc__.replace("``", "`"), page):
        for kind, fields in reference.FIELDS.items():
            assert f"`{kind}`" in text
            for name in fields:
                assert f'`"{name}"' in text, (kind, name)
        for name in (*reference.DECISION_FIELDS, *reference.PLAN_FIELDS):
            assert f'"{name}"' in text, name
