"""The command line on bad input: every mistake is exit 2 and one line, never a traceback.

Covers argument parsing (seed lists, seeds, counts), saved policies that are malformed or made
for another problem, run folders that are not study runs, warnings, terminal-safe output and
which file a problem argument names.
"""

from __future__ import annotations

import json
import re
import shutil
import warnings
from pathlib import Path

import pytest
from cli_run import one_error_line, run

import hrc_asp
import hrc_asp.errors
from hrc_asp.cli import main, problem_commands
from hrc_asp.cli.common import MAX_SEED, MAX_SEEDS, _seeds
from hrc_asp.output import terminal_safe
from hrc_asp.problem.validation import MAX_TASKS


def usage_error(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    """The error line of an argparse refusal (exit 2; usage, then one error line)."""
    with pytest.raises(SystemExit) as caught:
        main(list(argv))
    assert caught.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.splitlines()
    assert lines[0].startswith("usage: hrc-asp")
    errors = [line for line in lines if ": error: " in line]
    assert len(errors) == 1 and errors[0] == lines[-1], err
    return errors[0]


# ----------------------------------------------------------------------------- seeds


@pytest.mark.parametrize(("text", "expected"), [
    ("5", (0, 1, 2, 3, 4)), ("1", (0,)), ("2-6", (2, 3, 4, 5, 6)), ("1,3,7", (1, 3, 7)),
    ("1,4-6", (1, 4, 5, 6)), ("3-3", (3,)), ("0,0,1", (0, 1)), (" 2 , 4 ", (2, 4)),
])
def test_seed_lists(text: str, expected: tuple[int, ...]) -> None:
    assert _seeds(text) == expected


def test_seed_list_limits() -> None:
    assert len(_seeds(str(MAX_SEEDS))) == MAX_SEEDS
    assert len(_seeds(f"0-{MAX_SEEDS - 1}")) == MAX_SEEDS
    assert _seeds(f"{MAX_SEED - 1}-{MAX_SEED}") == (MAX_SEED - 1, MAX_SEED)


@pytest.mark.parametrize(("text", "fragment"), [
    ("5-2", "range 5-2 is empty"),
    ("3-", "'3-'"),
    ("-3", "'-3'"),
    ("1,-3", "'-3'"),
    ("0", "at least one seed"),
    ("1,,2", "''"),
    ("x", "'x'"),
    ("2-x", "'2-x'"),
    ("1-2-3", "'1-2-3'"),
    ("0-100000000", f"at most {MAX_SEEDS} seeds"),
    ("100000000", f"at most {MAX_SEEDS} seeds"),
    (f"0-{MAX_SEEDS}", f"at most {MAX_SEEDS} seeds"),
    (",".join(f"{a}-{a + 999}" for a in range(0, 20_000, 1000)), f"at most {MAX_SEEDS} seeds"),
    (str(MAX_SEED + 1) + ",1", f"between 0 and {MAX_SEED}"),
    ("9" * 5000, "'99999"),
])
@pytest.mark.parametrize("command", [["reproduce"], ["hrc-study"]])
def test_bad_seed_lists_are_refused_at_once(capsys: pytest.CaptureFixture[str], command: list[str],
                                            text: str, fragment: str) -> None:
    # --episodes 0 after it: were the seeds accepted, that would be the error, not a long run.
    line = usage_error(capsys, *command, f"--seeds={text}", "--episodes", "0")
    assert "argument --seeds: " in line and fragment in line, line


@pytest.mark.parametrize("command", [  # each ends in a bad argument after --seed: no long run
    ["generate", "--tasks", "3"], ["train", "qlearning", "--out", "never", "--episodes", "0"],
    ["train-hrc", "robot", "--out", "never", "--steps", "0"], ["play", "--human-option", "x"],
])
@pytest.mark.parametrize("seed", ["-1", str(MAX_SEED + 1), "1.5", "x"])
def test_bad_seed_is_a_usage_error(capsys: pytest.CaptureFixture[str], command: list[str],
                                   seed: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                   ) -> None:
    monkeypatch.chdir(tmp_path)
    line = usage_error(capsys, *command[:1], f"--seed={seed}", *command[1:])
    assert "argument --seed: " in line and f"between 0 and {MAX_SEED}" in line, line
    assert not (tmp_path / "never").exists()


def test_largest_seed_generates(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "generate", "--tasks", "4", "--seed", str(MAX_SEED))
    assert code == 0 and hrc_asp.parse_problem(out).n_tasks == 4


@pytest.mark.parametrize(("argv", "fragment"), [
    (["--preferences", "-1"], "argument --preferences: "),
    (["--preferences", "1001"], "argument --preferences: "),
    (["--tools", "1025"], "argument --tools: "),
])
def test_bad_generator_counts_are_usage_errors(capsys: pytest.CaptureFixture[str],
                                               argv: list[str], fragment: str) -> None:
    line = usage_error(capsys, "generate", "--tasks", "5", *argv)
    assert fragment in line


def test_too_many_tasks_are_refused_at_once(capsys: pytest.CaptureFixture[str]) -> None:
    line = usage_error(capsys, "generate", "--tasks", "4000")
    assert "argument --tasks: " in line and f"between 1 and {MAX_TASKS}, got 4000" in line, line
    code, out, _ = run(capsys, "generate", "--tasks", str(MAX_TASKS), "--preferences", "0")
    assert code == 0 and hrc_asp.parse_problem(out).n_tasks == MAX_TASKS


# ----------------------------------------------------------------------------- sequence


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A Q-Learning policy for the airplane, saved by ``hrc-asp train``."""
    folder = tmp_path_factory.mktemp("policy") / "q"
    assert main(["train", "qlearning", "--episodes", "3", "--out", str(folder)]) == 0
    return folder


def copy_policy(trained: Path, tmp_path: Path) -> Path:
    folder = tmp_path / "copy"
    shutil.copytree(trained, folder)
    return folder


def test_sequence_of_a_saved_policy_works(trained: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    capsys.readouterr()
    code, _, err = run(capsys, "sequence", str(trained), "--json")
    assert code in (0, 1) and err == ""


@pytest.mark.parametrize("policy_json", [
    "[1, 2", "[]", "3", "{}", '{"algorithm": "frobnicate"}', '{"algorithm": "qlearning"}',
    '{"algorithm": "qlearning", "n_tasks": "x", "initial_q": 0, "table": "qtable.npz"}',
    '{"algorithm": "qlearning", "n_tasks": 8, "initial_q": 0, "table": "absent.npz"}',
    '{"algorithm": "dqn"}',
])
def test_sequence_on_a_malformed_policy(trained: Path, tmp_path: Path, policy_json: str,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    folder = copy_policy(trained, tmp_path)
    (folder / "policy.json").write_text(policy_json)
    capsys.readouterr()
    code, out, err = run(capsys, "sequence", str(folder))
    assert code == 2 and out == ""
    assert str(folder) in one_error_line(err)


def test_sequence_on_a_policy_for_another_problem(trained: Path, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    other = tmp_path / "five.toml"
    other.write_text(hrc_asp.problem_to_toml(hrc_asp.generate(5, 2)))
    capsys.readouterr()
    code, out, err = run(capsys, "sequence", str(trained), "--problem", str(other))
    assert code == 2 and out == ""
    line = one_error_line(err)
    assert str(trained) in line and "does not fit" in line and str(other) in line


def test_sequence_on_a_malformed_environment_file(trained: Path, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    folder = copy_policy(trained, tmp_path)
    (folder / "environment.json").write_text("[1]")
    capsys.readouterr()
    code, _, err = run(capsys, "sequence", str(folder))
    assert code == 2 and "environment.json: not a JSON object" in one_error_line(err)


# ----------------------------------------------------------------------------- plot

HEADER = ("algorithm,setting,seed,episode,sequence,assembly_time,deterministic_time,unwanted,"
          "finished,invalid_actions\n")
GOOD_LOG = HEADER + "qlearning,deterministic,0,0,7 1 8 4 5 2 6 3,67.0,67.0,False,True,0\n"


@pytest.mark.parametrize("files", [
    {},
    {"trials/a.csv": ""},
    {"trials/a.csv": "garbage\n"},
    {"trials/a.csv": "algorithm,setting\nqlearning,deterministic\n"},
    {"trials/a.csv": HEADER + "qlearning,deterministic,x,0,1 2,3.0,3.0,False,True,0\n"},
    {"trials/a.csv": HEADER + "qlearning,deterministic,0,0,1 2,fast,3.0,False,True,0\n"},
    {"trials/a.csv": b"\xff\xfe\x00garbage"},
    {"study.json": "[1]", "trials/a.csv": GOOD_LOG},
    {"study.json": "{not json", "trials/a.csv": GOOD_LOG},
    {"study.json": '{"config": 3}', "trials/a.csv": GOOD_LOG},
])
def test_plot_on_a_garbage_run_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                      files: dict[str, str | bytes]) -> None:
    run_dir = tmp_path / "run"
    (run_dir / "trials").mkdir(parents=True)
    for name, content in files.items():
        path = run_dir / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
    code, out, err = run(capsys, "plot", str(run_dir))
    assert code == 2 and out == ""
    assert str(run_dir) in one_error_line(err)


def test_plot_on_a_folder_without_trials(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "plot", str(tmp_path))
    assert code == 2 and "no trials/ folder" in one_error_line(err)


# ----------------------------------------------------------------------------- warnings

ALL_UNWANTED = """[problem]
name = "t"
tool_change_time = 1.0
[[tasks]]
id = 1
base_time = 1.0
tool = 1
[[tasks]]
id = 2
base_time = 1.0
tool = 1
[[preferences]]
kind = "adjacent"
first = 1
then = 2
[[preferences]]
kind = "adjacent"
first = 2
then = 1
"""


@pytest.mark.parametrize("command", ["stats", "solve"])
def test_warnings_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                               command: str) -> None:
    path = tmp_path / "all-unwanted.toml"
    path.write_text(ALL_UNWANTED)
    before = warnings.showwarning
    code, _, err = run(capsys, command, str(path))
    assert code in (0, 1)
    assert err == (f"warning: {path}: preferences: every feasible sequence is unwanted, so "
                   "every finished episode is rewarded -1\n")
    assert warnings.showwarning is before  # only the command line prints warnings its way


# ----------------------------------------------------------------------------- output injection


@pytest.mark.parametrize(("text", "shown"), [
    ("plain", "plain"), ("café ✓", "café ✓"), ("a\x1b[31mb", "a\\x1b[31mb"), ("a\nb", "a\\nb"),
    ("a\rb\tc", "a\\rb\\tc"), ("\x07\x7f\x9b", "\\x07\\x7f\\x9b"), ("a\u202eb", "a\\u202eb"),
    ("a\u2028b", "a\\u2028b"), ("bad\udcffname", "bad\\udcffname"), ("a\\x1b", "a\\x1b"),
])
def test_terminal_safe(text: str, shown: str) -> None:
    assert terminal_safe(text) == shown
    assert terminal_safe(text).isprintable()


def test_file_names_are_escaped(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "evil\x1b[2J\nname.toml"
    path.write_text(hrc_asp.problem_to_toml(hrc_asp.generate(3, 0)))
    code, out, err = run(capsys, "validate", str(path))
    assert code == 0 and "\x1b" not in out and out.count("\n") == 1
    assert "evil\\x1b[2J\\nname.toml: valid (3 tasks" in out
    path.unlink()
    code, out, err = run(capsys, "stats", str(path))
    line = one_error_line(err)  # whitespace in a message is folded into one space
    assert code == 2 and "\x1b" not in err and "evil\\x1b[2J name.toml: no such file" in line


def test_problem_names_are_escaped(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    problem = hrc_asp.generate(3, 0, name="trojan\u202eelif\u2066")
    path = tmp_path / "p.toml"
    path.write_text(hrc_asp.problem_to_toml(problem))
    code, out, _ = run(capsys, "stats", str(path))
    assert code == 0 and "\u202e" not in out and "\u2066" not in out
    assert "problem            trojan\\u202eelif\\u2066 (3 tasks)" in out


def test_play_escapes_the_problem_name(tmp_path: Path) -> None:
    from hrc_asp.cli.play import play
    from hrc_asp.envs.hrc_assembly_v0 import parallel_env
    from hrc_asp.policies.team import robot_policy

    problem = hrc_asp.load_problem("airplane").replace(name="air\u202eplane")
    env = parallel_env(problem=problem, render_mode="ansi")
    robot = robot_policy("greedy", env.problem)
    written: list[str] = []
    assert play(env, robot, seed=0, read=lambda prompt: "q", write=written.append) is None
    shown = "\n".join(written)
    assert "\u202e" not in shown and "air\\u202eplane: clock" in shown


# ----------------------------------------------------------------------------- which problem


@pytest.fixture
def shadowing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A working folder holding a file named like the built-in problem (not a problem file)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "airplane").write_text("this is not a problem file\n")
    return tmp_path


def test_a_built_in_name_is_never_shadowed_by_a_file(shadowing: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    assert hrc_asp.load_problem("airplane").n_tasks == 8
    code, out, err = run(capsys, "solve", "airplane")
    assert code == 0 and out.startswith("67 t.u.: ") and err == ""
    (shadowing / "airplane").unlink()
    (shadowing / "airplane").mkdir()
    assert hrc_asp.load_problem("airplane").n_tasks == 8


@pytest.mark.parametrize("spelling", ["./airplane", "sub/../airplane", "ABSOLUTE"])
def test_a_path_names_the_file(shadowing: Path, spelling: str) -> None:
    (shadowing / "sub").mkdir()
    spelling = str(shadowing / "airplane") if spelling == "ABSOLUTE" else spelling
    with pytest.raises(hrc_asp.ProblemError, match=re.escape(f"{spelling}: not valid TOML")):
        hrc_asp.load_problem(spelling)
    with pytest.raises(hrc_asp.ProblemError, match="not valid TOML"):
        hrc_asp.load_problem(Path("airplane"))  # a Path is always a file


def test_a_toml_name_is_a_file(shadowing: Path) -> None:
    with pytest.raises(hrc_asp.ProblemError, match=r"^airplane\.toml: no such file"):
        hrc_asp.load_problem("airplane.toml")
    (shadowing / "airplane.toml").write_text(hrc_asp.problem_to_toml(hrc_asp.generate(3, 0)))
    assert hrc_asp.load_problem("airplane.toml").n_tasks == 3


def test_help_says_how_to_name_a_file_like_a_built_in(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["stats", "--help"])
    assert "./airplane" in " ".join(capsys.readouterr().out.split())


def test_json_output_is_plain_json(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    problem = hrc_asp.generate(3, 0, name="trojan\u202e")
    path = tmp_path / "p.toml"
    path.write_text(hrc_asp.problem_to_toml(problem))
    code, out, _ = run(capsys, "stats", str(path), "--json")
    assert code == 0 and json.loads(out)["problem"] == "trojan\u202e" and "\u202e" not in out


def test_play_with_a_robot_policy_for_another_problem(capsys: pytest.CaptureFixture[str],
                                                      tmp_path: Path) -> None:
    """6 tasks and 5 tools give the airplane's observation width (3N + 2T + 7 = 35) but other
    actions: a check of the width alone let this policy crash inside the network."""
    from hrc_asp.policies.team.ppo import RobotPPO

    problem = hrc_asp.generate(6, 0, n_tools=5)
    policy = RobotPPO(problem, seed=0, n_steps=32, batch_size=32, n_epochs=1).learn(
        steps=32).policy
    assert policy.network.observation_space.shape == (35,)
    folder = policy.save(tmp_path / "robot", trained_on={"mode": "robot"})
    code, _, err = run(capsys, "play", "--robot", str(folder))
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert str(folder) in err and "action" in err, err


# ----------------------------------------------------------------------------- error classes


@pytest.mark.parametrize("error", [
    hrc_asp.errors.ConfigurationError, hrc_asp.errors.StudyError, hrc_asp.errors.PluginError,
    hrc_asp.errors.PolicyFileError, hrc_asp.errors.InvalidActionError,
])
def test_every_library_error_is_one_line_exit_2(error: type[Exception],
                                                capsys: pytest.CaptureFixture[str],
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*args: object, **kwargs: object) -> None:
        raise error("x.toml: refused\nhere")

    monkeypatch.setattr(problem_commands, "solve_reference", refuse)
    code, out, err = run(capsys, "solve", "airplane")
    assert code == 2 and out == "" and err == "hrc-asp: error: x.toml: refused here\n"


def test_other_errors_are_not_taken_for_bad_input(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(*args: object, **kwargs: object) -> None:
        raise ValueError("a bug")

    monkeypatch.setattr(problem_commands, "solve_reference", broken)
    with pytest.raises(ValueError, match="a bug"):
        main(["solve", "airplane"])
