"""``hrc-asp evaluate``: a saved single-agent or team policy evaluated, as the study would."""

from __future__ import annotations

import contextlib
import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest

import hrc_asp
from hrc_asp.cli import main
from hrc_asp.experiments.teams import HRCStudyConfig, run_hrc_study


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def single(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """A Q-Learning policy for the airplane saved by ``hrc-asp train``, and what it printed."""
    folder = tmp_path_factory.mktemp("single") / "q"
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert main(["train", "qlearning", "--episodes", "30", "--out", str(folder)]) == 0
    return folder, buffer.getvalue()


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A one-seed HRC study with tiny budgets: its saved robot and pair, its episode log."""
    out = tmp_path_factory.mktemp("hrc")
    run_hrc_study(HRCStudyConfig(seeds=(3,), robot_steps=512, joint_steps=512, episodes=3),
                  out, jobs=1)
    return out


def test_single_agent_policy_sequence_time_gap_and_stochastic_mean(single, capsys):
    folder, printed = single
    # 'train' ends with the evaluation line of the same code path
    assert printed.splitlines()[-1].startswith("evaluation: ")
    code, out, err = run(capsys, "evaluate", str(folder), "--json", "--episodes", "4")
    assert code == 0 and err == ""
    doc = json.loads(out)
    airplane = hrc_asp.load_problem("airplane")
    actions = [airplane.index_of[tid] for tid in doc["sequence"]]
    assert sorted(doc["sequence"]) == list(range(1, 9)) and doc["kind"] == "single-agent"
    assert doc["time"] == airplane.sequence_time(actions)
    assert doc["unwanted"] == airplane.is_unwanted(doc["sequence"])
    assert doc["best_wanted_time"] == 67.0 and doc["gap"] == doc["time"] - 67.0
    assert doc["episodes"] == 4 and doc["stochastic_finished_rate"] == 1.0
    assert doc["stochastic_mean_time"] != doc["time"]  # the times were drawn
    default = json.loads(run(capsys, "evaluate", str(folder), "--json")[1])  # 20 episodes
    assert printed.splitlines()[-1] == (
        f"evaluation: {doc['time']:g} t.u. ({'unwanted' if doc['unwanted'] else 'wanted'}), "
        f"gap {doc['gap']:.2f} t.u. ({100 * doc['gap'] / 67:.2f} %) to the best wanted 67 t.u.; "
        f"mean {default['stochastic_mean_time']:.2f} ± {default['stochastic_std_time']:.2f} "
        "t.u. over 20 stochastic episodes (seed 0), unwanted "
        f"{default['stochastic_unwanted_rate']:.2f}, finished 1.00")
    # the same seed gives the same numbers, another seed other draws
    assert run(capsys, "evaluate", str(folder), "--json", "--episodes", "4")[1] == out
    other = json.loads(run(capsys, "evaluate", str(folder), "--json", "--episodes", "4",
                           "--seed", "5")[1])
    assert other["stochastic_mean_time"] != doc["stochastic_mean_time"]
    code, text, _ = run(capsys, "evaluate", str(folder), "--episodes", "4")
    assert code == 0 and f"sequence    {' '.join(map(str, doc['sequence']))}" in text
    assert "over 4 stochastic episodes (seed 0)" in text


def test_a_single_agent_policy_has_no_human_beside_it(single, capsys):
    code, _, err = run(capsys, "evaluate", str(single[0]), "--human-model", "fatigued")
    assert code == 2 and err.count("\n") == 1 and "team policies only" in err


def _study_rows(study: Path, method: str) -> list[dict[str, str]]:
    with open(study / "trials" / "seed03.csv", newline="") as handle:
        return [row for row in csv.DictReader(handle) if row["method"] == method]


@pytest.mark.parametrize(("mode", "method"), [("robot", "trained robot"),
                                              ("pair", "trained pair")])
def test_a_team_policy_gives_the_studys_episodes_for_the_same_seed(study, mode, method, capsys):
    folder = study / "policies" / f"{mode}-seed03"
    code, out, err = run(capsys, "evaluate", str(folder), "--episodes", "3", "--seed", "3",
                         "--json")
    assert code == 0 and err == ""
    doc = json.loads(out)
    (row,) = doc["humans"]
    logged = _study_rows(study, method)
    makespans = [float(r["makespan"]) for r in logged]
    assert doc["team"] == method and row["human"] == "fatigued" and row["seeds"] == 3
    assert row["makespan"] == pytest.approx(np.mean(makespans), abs=1e-12)
    assert row["makespan_std"] == pytest.approx(np.std(makespans), abs=1e-12)
    assert row["peak_fatigue"] == pytest.approx(
        np.mean([float(r["peak_fatigue"]) for r in logged]), abs=1e-12)
    assert row["unwanted"] == np.mean([int(r["unwanted"]) for r in logged])
    facts = json.loads((study / "hrc_study.json").read_text())
    assert row["optimum"]["makespan"] == facts["optimum"]["makespan"]
    assert row["gap"] == pytest.approx(row["makespan"] - facts["optimum"]["makespan"])


def test_a_team_policy_beside_several_humans_prints_the_studys_table(study, capsys):
    folder = study / "policies" / "robot-seed03"
    code, out, _ = run(capsys, "evaluate", str(folder), "--episodes", "2", "--human-model",
                       "fatigued", "--human-model", "preference", "--human-model",
                       "randomized")
    assert code == 0
    lines = out.splitlines()
    header = lines.index(next(line for line in lines if line.startswith("| human model |")))
    assert "| makespan [t.u.] | gap to optimum [t.u.] | unwanted rate |" in lines[header]
    rows = lines[header + 2:]
    assert [r.split(" | ")[0] for r in rows] == ["| fatigued", "| preference", "| randomized"]
    assert rows[2].split(" | ")[2] == "n/a"  # a randomized human has no single optimum
    assert "exact team optimum beside preference: " in out
    assert run(capsys, "evaluate", str(folder), "--episodes", "2", "--human-model",
               "fatigued", "--human-model", "preference", "--human-model", "randomized",
               )[1] == out


def test_train_hrc_ends_with_an_evaluation_line(tmp_path, capsys):
    folder = tmp_path / "robot"
    code, out, _ = run(capsys, "train-hrc", "robot", "--steps", "64", "--set", "n_steps=64",
                       "--set", "batch_size=64", "--set", "n_epochs=1", "--out", str(folder))
    assert code == 0
    last = out.splitlines()[-1]
    assert last.startswith("evaluation beside fatigued (20 episodes, seed 0): makespan ")
    doc = json.loads(run(capsys, "evaluate", str(folder), "--json")[1])
    row = doc["humans"][0]
    assert f"makespan {row['makespan']:.2f} ± {row['makespan_std']:.2f} t.u." in last
    assert (folder / "problem.toml").is_file()


@pytest.mark.parametrize("content", [None, "[1, 2]", '{"algorithm": "nope"}', "{not json",
                                     '{"algorithm": "ppo", "trained_on": {"mode": "robot"}}'])
def test_a_malformed_policy_folder_is_one_error_line(tmp_path, content, capsys):
    folder = tmp_path / "p"
    folder.mkdir()
    if content is not None:
        (folder / "policy.json").write_text(content)
    code, out, err = run(capsys, "evaluate", str(folder))
    assert code == 2 and out == "" and "Traceback" not in err
    assert err.count("\n") == 1 and err.startswith("hrc-asp: error: ") and str(folder) in err
