"""``hrc-asp recordings``: validate finds a tampered file, summary counts what the files hold,
export writes tables that read back (CSV and Parquet), and bad arguments get one line, exit 2."""

from __future__ import annotations

import csv
import json
import statistics
import sys
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from cli_run import one_error_line, run

from hrc_asp.cli import main
from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.experiments.play import PlaySession
from hrc_asp.experiments.recordings import (
    RecordingWriter,
    participant_header,
    read_recording,
    read_recordings,
    simulate_recordings,
)
from hrc_asp.experiments.recordings_tables import table_columns, table_rows
from hrc_asp.experiments.session_robots import session_robot


def events(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]


PLAN = [{"episode": i, "condition": condition, "problem": "airplane", "robot": "greedy",
         "seed": i} for i, condition in enumerate("ABA")]
SETTING = {"problem": "airplane", "robot": "greedy"}


class Clock:
    """A wall clock the test moves: each choice takes the seconds it is told."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def _env() -> object:
    return hrc_assembly_v0.parallel_env("airplane", human_model="fatigued",
                                        invalid_action="raise")


def _choose(session: PlaySession, clock: Clock, seconds: float, rest: bool = False) -> bool:
    """The first open task (or wait, with ``rest``, where waiting is allowed), chosen after
    ``seconds``; whether it waited."""
    clock.now += seconds
    waits = rest and session.can_wait
    session.choose(session.team.wait if waits else session.moves()[0].action)
    return waits


def play_anna(path: Path) -> dict[str, int]:
    """Participant ``anna`` plays by hand: episode 0 (condition A) to its end at 2 s a
    decision; episode 1 (B) at 4 s a decision, resting at the first chance, interrupted after
    two decisions and resumed from the file; episode 2 (A): one decision of 3 s, then she
    stops. What was done, counted as it was done."""
    clock, done = Clock(), {"decisions_0": 0, "decisions_1": 0, "rests_1": 0}
    env = _env()
    writer = RecordingWriter(path, participant_header("anna", "study", PLAN))
    session = PlaySession(env, session_robot("greedy", env.problem), seed=0, writer=writer,
                          episode=0, condition="A", setting=SETTING, clock=clock)
    while not session.over:
        _choose(session, clock, 2.0)
        done["decisions_0"] += 1
    session = PlaySession(env, session_robot("greedy", env.problem), seed=1, writer=writer,
                          episode=1, condition="B", setting=SETTING, clock=clock)
    for _ in range(2):
        done["rests_1"] += _choose(session, clock, 4.0, rest=not done["rests_1"])
        done["decisions_1"] += 1
    writer.close()  # the tab is closed; the session is rebuilt from the file
    writer = RecordingWriter(path)
    session = PlaySession.resume(env, session_robot("greedy", env.problem),
                                 read_recording(path).episode(1), writer=writer, clock=clock)
    while not session.over:
        done["rests_1"] += _choose(session, clock, 4.0, rest=not done["rests_1"])
        done["decisions_1"] += 1
    session = PlaySession(env, session_robot("greedy", env.problem), seed=2, writer=writer,
                          episode=2, condition="A", setting=SETTING, clock=clock)
    _choose(session, clock, 3.0)
    session.stop()
    writer.close()
    return done


@pytest.fixture(scope="module")
def played(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, int]]:
    """A folder of two recordings: ``anna`` played by hand (:func:`play_anna`) and ``sim``,
    two episodes of a simulated Boltzmann-fatigued human (wall-clock times 0)."""
    out = tmp_path_factory.mktemp("recordings")
    done = play_anna(out / "anna.jsonl")
    simulate_recordings("airplane", "boltzmann-fatigued", {"beta": 0.5}, episodes=2, seed=1,
                        out=out, participant="sim")
    return out, done


@pytest.fixture(scope="module")
def folder(played: tuple[Path, dict[str, int]]) -> Path:
    return played[0]


def files(folder: Path) -> list[Path]:
    found = sorted(folder.glob("*.jsonl"))
    assert [path.stem for path in found] == ["anna", "sim"]
    return found


def hand_count(path: Path) -> dict[str, Any]:
    """A participant's summary counted from the file's lines themselves."""
    lines = events(path)
    ends = [e for e in lines if e["event"] == "episode_end" and e["finished"]]
    asked = [e for e in lines if e["event"] == "step" and e["asked"]]
    return {"group": path.stem,
            "episodes": sum(e["event"] == "episode_start" for e in lines),
            "finished": len(ends),
            "wanted": sum(e["verdict"] == "wanted" for e in ends),
            "unwanted": sum(e["verdict"] == "unwanted" for e in ends),
            "mean_makespan": statistics.fmean(e["makespan"] for e in ends),
            "decisions": len(asked),
            "mean_decision_s": statistics.fmean(e["decision"]["decision_s"] for e in asked),
            "rests": sum(e["human"] == "wait" for e in asked),
            "resumes": sum(e["event"] == "resume" for e in lines)}


# ----------------------------------------------------------------------------- validate


def test_validate_passes_what_was_played_and_simulated(
        folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "recordings", "validate", str(folder))
    assert (code, err) == (0, "")
    assert out == "2 recordings, all valid\n"


def _tamper(source: Path, target: Path, change: Any) -> None:
    lines = events(source)
    change(lines)
    target.write_text("".join(json.dumps(e) + "\n" for e in lines), encoding="utf-8")


def test_validate_catches_a_tampered_makespan_and_a_forged_move(
        folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    anna, sim = files(folder)

    def later_makespan(lines: list[dict[str, Any]]) -> None:
        end = next(e for e in lines if e["event"] == "episode_end")
        end["makespan"] += 1.0

    def forged_move(lines: list[dict[str, Any]]) -> None:  # a task that was not open
        step = next(e for e in lines if e["event"] == "step" and e["asked"]
                    and e["decision"]["done"])
        step["human"] = step["decision"]["done"][0]

    _tamper(anna, tmp_path / "anna.jsonl", later_makespan)
    _tamper(sim, tmp_path / "sim.jsonl", forged_move)
    code, out, err = run(capsys, "recordings", "validate", str(tmp_path / "anna.jsonl"),
                         str(tmp_path / "sim.jsonl"), str(anna))
    assert (code, err) == (1, "")
    *problems, last = out.splitlines()
    assert last == "3 recordings, 2 with problems"
    assert len(problems) == 2, out
    assert problems[0].startswith(f"{tmp_path / 'anna.jsonl'}: episode 0: episode_end field "
                                  "'makespan' is ")
    assert problems[1] == (f"{tmp_path / 'sim.jsonl'}: participant sim, episode 0, step 1: an "
                           "invalid move: human: task 8 is already done")


def test_validate_names_a_malformed_line(tmp_path: Path, folder: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.jsonl"
    text = (folder / "sim.jsonl").read_text(encoding="utf-8").splitlines(keepends=True)
    bad.write_text(text[0] + "{not json}\n" + "".join(text[1:]), encoding="utf-8")
    code, out, _ = run(capsys, "recordings", "validate", str(bad))
    assert code == 1
    assert out == (f"{bad}:2: malformed JSON (Expecting property name enclosed in double "
                   "quotes at column 2)\n1 recording, 1 with problems\n")


def test_validate_notes_a_torn_last_line_without_failing(
        tmp_path: Path, folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    torn = tmp_path / "torn.jsonl"
    text = (folder / "sim.jsonl").read_text(encoding="utf-8")
    torn.write_text(text + '{"event": "step", "se', encoding="utf-8")
    code, out, _ = run(capsys, "recordings", "validate", str(torn))
    assert code == 0
    lines = len(text.splitlines())
    assert out == (f"note: {torn}:{lines + 1}: a torn last line (an interrupted write), "
                   "ignored\n1 recording, all valid\n")


# ----------------------------------------------------------------------------- summary


def test_summary_by_participant_counts_what_was_played(
        played: tuple[Path, dict[str, int]], capsys: pytest.CaptureFixture[str]) -> None:
    folder, done = played
    code, out, err = run(capsys, "recordings", "summary", str(folder), "--by", "participant",
                         "--json")
    assert (code, err) == (0, "")
    summary = json.loads(out)
    assert list(summary) == ["participant"]
    anna, sim = summary["participant"]
    assert done["rests_1"] == 1
    decisions = done["decisions_0"] + done["decisions_1"] + 1
    seconds = 2.0 * done["decisions_0"] + 4.0 * done["decisions_1"] + 3.0
    assert {k: anna[k] for k in ("group", "episodes", "finished", "decisions", "rests",
                                 "resumes")} == {
        "group": "anna", "episodes": 3, "finished": 2, "decisions": decisions, "rests": 1,
        "resumes": 1}
    assert anna["mean_decision_s"] == pytest.approx(seconds / decisions)
    assert anna["wanted"] + anna["unwanted"] == 2
    assert {k: sim[k] for k in ("group", "episodes", "finished", "mean_decision_s",
                                "resumes")} == {
        "group": "sim", "episodes": 2, "finished": 2, "mean_decision_s": 0.0, "resumes": 0}
    for row, path in zip(summary["participant"], files(folder), strict=True):
        assert row == pytest.approx(hand_count(path))


def test_summary_by_condition_pools_the_participants(
        played: tuple[Path, dict[str, int]], capsys: pytest.CaptureFixture[str]) -> None:
    folder, done = played
    code, out, _ = run(capsys, "recordings", "summary", str(folder), "--json")
    assert code == 0
    summary = json.loads(out)
    assert list(summary) == ["participant", "condition"]
    a, b, simulated = summary["condition"]
    ends = {e["episode"]: e for e in events(folder / "anna.jsonl")
            if e["event"] == "episode_end"}
    assert (a["group"], a["episodes"], a["finished"], a["decisions"], a["rests"],
            a["resumes"]) == ("A", 2, 1, done["decisions_0"] + 1, 0, 0)
    assert a["mean_makespan"] == ends[0]["makespan"]  # the stopped episode 2 is not counted
    assert a["mean_decision_s"] == pytest.approx(
        (2.0 * done["decisions_0"] + 3.0) / (done["decisions_0"] + 1))
    assert (a["wanted"], a["unwanted"]) == \
        ((1, 0) if ends[0]["verdict"] == "wanted" else (0, 1))
    assert (b["group"], b["episodes"], b["finished"], b["decisions"], b["rests"],
            b["resumes"]) == ("B", 1, 1, done["decisions_1"], 1, 1)
    assert b["mean_makespan"] == ends[1]["makespan"]
    assert b["mean_decision_s"] == pytest.approx(4.0)
    assert (simulated["group"], simulated["episodes"]) == ("simulated", 2)
    for key in ("episodes", "finished", "wanted", "unwanted", "decisions", "rests", "resumes"):
        assert sum(row[key] for row in summary["condition"]) == \
            sum(row[key] for row in summary["participant"]), key


def test_summary_prints_a_table_per_grouping(folder: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "recordings", "summary", str(folder / "anna.jsonl"))
    assert code == 0
    counts = hand_count(folder / "anna.jsonl")
    participant, condition = out.split("\n\n")
    header, row = participant.splitlines()
    assert header.split() == ["participant", "episodes", "finished", "wanted", "unwanted",
                              "mean_makespan", "decisions", "mean_decision_s", "rests",
                              "resumes"]
    assert row.split() == ["anna", "3", "2", str(counts["wanted"]), str(counts["unwanted"]),
                           f"{counts['mean_makespan']:.2f}", str(counts["decisions"]),
                           f"{counts['mean_decision_s']:.2f}", "1", "1"]
    assert [line.split()[0] for line in condition.splitlines()] == ["condition", "A", "B"]


# ----------------------------------------------------------------------------- export


def _from_csv(value: str, kind: str) -> Any:
    if value == "":
        return None
    if kind in ("ints", "floats", "json"):
        return json.loads(value)
    return {"int": int, "float": float, "str": str,
            "bool": {"true": True, "false": False}.__getitem__}[kind](value)


@pytest.mark.parametrize("table", ["decisions", "episodes", "steps"])
def test_export_csv_reads_back_row_for_row(table: str, folder: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / f"{table}.csv"
    code, stdout, err = run(capsys, "recordings", "export", str(folder), "-o", str(out),
                            "--table", table)
    assert (code, err) == (0, "")
    rows = table_rows(read_recordings([folder]), table)
    assert stdout == f"2 recordings: {len(rows)} {table} rows -> {out}\n"
    columns = table_columns(table)
    with out.open(newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        assert reader.fieldnames == [column.name for column in columns]
        back = [{c.name: _from_csv(line[c.name], c.kind) for c in columns} for line in reader]
    assert back == [{c.name: row[c.name] for c in columns} for row in rows]


def test_export_decisions_holds_every_asked_step(folder: Path, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "decisions.csv"
    assert run(capsys, "recordings", "export", str(folder), "-o", str(out))[0] == 0
    with out.open(newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    asked = [(path.stem, e) for path in files(folder) for e in events(path)
             if e["event"] == "step" and e["asked"]]
    assert len(rows) == len(asked)
    for row, (participant, step) in zip(rows, asked, strict=True):
        decision = step["decision"]
        assert (row["participant"], int(row["episode"]), int(row["step"])) == \
            (participant, step["episode"], step["step"])
        assert row["choice"] == str(step["human"])
        assert row["robot_move"] == str(step["robot"])
        assert json.loads(row["options"]) == [o["task"] for o in decision["options"]]
        assert float(row["decision_s"]) == decision["decision_s"]
        assert float(row["clock"]) == step["clock"]


def test_export_parquet_reads_back_with_pyarrow(folder: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    for table in ("decisions", "episodes"):
        out = tmp_path / f"{table}.parquet"
        code, _, err = run(capsys, "recordings", "export", str(folder), "-o", str(out),
                           "--table", table)
        assert (code, err) == (0, "")
        rows = table_rows(read_recordings([folder]), table)
        back = pq.read_table(out)
        assert back.column_names == [column.name for column in table_columns(table)]
        decoded = [{name: json.loads(value) if kind == "json" and value is not None else value
                    for (name, value), kind in zip(
                        row.items(), [c.kind for c in table_columns(table)], strict=True)}
                   for row in back.to_pylist()]
        assert decoded == [{c.name: row[c.name] for c in table_columns(table)} for row in rows]
    episodes = pq.read_table(tmp_path / "episodes.parquet")
    sequence = episodes.schema.field("sequence").type
    assert pa.types.is_list(sequence) and pa.types.is_int64(sequence.value_type)
    assert episodes.num_rows == 5
    assert episodes.column("resumes").to_pylist() == [0, 1, 0, 0, 0]
    assert episodes.column("stopped").to_pylist() == [False, False, True, False, False]


# ----------------------------------------------------------------------------- bad arguments


def test_export_to_parquet_without_pyarrow_names_the_extra(
        folder: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow raises ImportError
    out = tmp_path / "decisions.parquet"
    code, _, err = run(capsys, "recordings", "export", str(folder), "-o", str(out))
    assert code == 2
    assert one_error_line(err) == ("hrc-asp: error: writing Parquet needs PyArrow: pip install "
                                   "'hrc-asp[parquet]'")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("argv", "message"), [
    (["validate", "{tmp}/missing.jsonl"], "{tmp}/missing.jsonl: no such file or folder"),
    (["summary", "{tmp}"], "{tmp}: no recordings (*.jsonl) in this folder"),
    (["export", "{folder}", "-o", "{tmp}/out.xlsx"],
     "{tmp}/out.xlsx: the file must end in .csv or .parquet"),
    (["export", "{folder}", "-o", "{tmp}/kept.csv"],
     "{tmp}/kept.csv: exists already; give --force to replace it"),
])
def test_bad_arguments_get_one_line_and_exit_2(argv: list[str], message: str, folder: Path,
                                               tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "kept.csv").write_text("kept", encoding="utf-8")
    given = [arg.format(tmp=tmp_path, folder=folder) for arg in argv]
    code, out, err = run(capsys, "recordings", *given)
    assert (code, out) == (2, "")
    assert one_error_line(err) == "hrc-asp: error: " + message.format(tmp=tmp_path)
    assert (tmp_path / "kept.csv").read_text(encoding="utf-8") == "kept"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept.csv"]


def test_unknown_table_and_grouping_are_usage_errors(
        folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for argv in (["export", str(folder), "-o", str(tmp_path / "x.csv"), "--table", "moves"],
                 ["summary", str(folder), "--by", "robot"]):
        with pytest.raises(SystemExit) as exit_:
            main(["recordings", *argv])
        assert exit_.value.code == 2
        assert "invalid choice" in capsys.readouterr().err


def test_an_episode_in_progress_is_started_but_not_finished(
        folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lines = events(folder / "anna.jsonl")
    assert [e["event"] for e in lines[-2:]] == ["stop", "episode_end"]
    cut = tmp_path / "anna.jsonl"  # the server stopped before episode 2 ended
    cut.write_text("".join(json.dumps(e) + "\n" for e in lines[:-2]), encoding="utf-8")
    code, out, _ = run(capsys, "recordings", "validate", str(cut))
    assert (code, out) == (0, f"note: {cut}: episode 2: unfinished (no episode_end); it can be "
                              "resumed\n1 recording, all valid\n")
    out_csv = tmp_path / "episodes.csv"
    assert run(capsys, "recordings", "export", str(cut), "-o", str(out_csv), "--table",
               "episodes")[0] == 0
    with out_csv.open(newline="", encoding="utf-8") as handle:
        last = list(csv.DictReader(handle))[-1]
    assert (last["episode"], last["finished"], last["stopped"], last["verdict"],
            last["makespan"], last["decisions"]) == ("2", "false", "false", "not finished", "",
                                                     "1")
    code, out, _ = run(capsys, "recordings", "summary", str(cut), "--by", "condition", "--json")
    a = json.loads(out)["condition"][0]
    assert (a["group"], a["episodes"], a["finished"]) == ("A", 2, 1)
