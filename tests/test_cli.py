"""The hrc-asp command line: outputs, exit codes, determinism of `generate`."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import hrc_asp
from hrc_asp.cli import main


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_stats_json_for_the_airplane(capsys):
    code, out, err = run(capsys, "stats", "airplane", "--json")
    assert code == 0 and err == ""
    doc = json.loads(out)
    assert set(doc) == {"problem", "tasks", "sequences", "time", "optimal", "unwanted_fraction",
                        "best_wanted"}
    assert doc["problem"] == "airplane" and doc["tasks"] == 8 and doc["sequences"] == 3360
    assert doc["time"] == {"min": 67.0, "max": 76.5, "mean": pytest.approx(72.2142857)}
    assert doc["optimal"]["time"] == 67.0 and doc["optimal"]["count"] == 12
    assert [7, 1, 8, 4, 5, 2, 6, 3] in doc["optimal"]["sequences"]
    assert doc["unwanted_fraction"] == pytest.approx(780 / 3360)
    assert doc["best_wanted"]["time"] == 67.0


def test_solve_json_and_text(capsys):
    code, out, _ = run(capsys, "solve", "airplane", "--json")
    doc = json.loads(out)
    assert code == 0 and doc["time"] == 67.0
    problem = hrc_asp.load_problem("airplane")
    seq = [problem.index_of[i] for i in doc["sequence"]]
    assert problem.is_feasible(seq) and not problem.is_unwanted(doc["sequence"])
    assert problem.sequence_time(seq) == 67.0
    code, out, _ = run(capsys, "solve", "airplane")
    assert code == 0 and out.startswith("67 t.u.: ")


def test_stats_text(capsys):
    code, out, _ = run(capsys, "stats", "airplane")
    assert code == 0
    assert "sequences          3360" in out and "67 / 72.21 / 76.5" in out


def test_generate_is_deterministic_and_valid(capsys, tmp_path):
    _, first, _ = run(capsys, "generate", "--tasks", "9", "--seed", "4")
    _, second, _ = run(capsys, "generate", "--tasks", "9", "--seed", "4")
    _, other, _ = run(capsys, "generate", "--tasks", "9", "--seed", "5")
    assert first == second != other
    out = tmp_path / "sub" / "p.toml"
    assert run(capsys, "generate", "--tasks", "9", "--seed", "4", "--out", str(out))[0] == 0
    assert out.read_text() == first
    assert run(capsys, "validate", str(out))[0] == 0
    assert hrc_asp.load_problem(out) == hrc_asp.generate(9, 4)
    assert run(capsys, "stats", str(out), "--json")[0] == 0


@pytest.mark.parametrize("argv", [
    [], ["stats"], ["frobnicate"], ["generate"], ["generate", "--tasks", "0"],
    ["generate", "--tasks", "x"], ["generate", "--tasks", "3", "--edge-probability", "2"],
    ["stats", "airplane", "--max-sequences", "-1"],
])
def test_wrong_arguments_exit_2(capsys, argv):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert "usage:" in capsys.readouterr().err


def test_unknown_problem_is_one_line_exit_2(capsys):
    code, out, err = run(capsys, "solve", "no-such-problem")
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("hrc-asp: error: no-such-problem: no such file")


def test_help_for_every_command():
    for command in ("validate", "stats", "solve", "generate"):
        result = subprocess.run([sys.executable, "-m", "hrc_asp.cli", command, "--help"],
                                capture_output=True, text=True, check=False)
        assert result.returncode == 0 and "usage: hrc-asp" in result.stdout


def test_a_reader_that_closes_the_pipe_gets_the_line_and_no_error():
    """`hrc-asp solve airplane | head -1`: the line, and nothing on stderr."""
    command = [sys.executable, "-m", "hrc_asp.cli", "solve", "airplane"]
    # A reader that closes the pipe before anything is written: the write meets a broken pipe.
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    process.stdout.close()
    err = process.stderr.read()
    assert process.wait(timeout=120) == 1 and err == ""
    head = shutil.which("head")
    if head is not None:  # the command itself: the line it shows, nothing on stderr
        with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE) as first:
            shown = subprocess.run([head, "-1"], stdin=first.stdout, capture_output=True,
                                   text=True, check=True, timeout=120)
            first.stdout.close()
            assert first.stderr.read() == b"" and first.wait(timeout=120) in (0, 1)
        assert shown.stdout == "67 t.u.: 7 1 8 4 5 2 6 3\n"


AIRPLANE_FILE = str(Path(hrc_asp.__file__).parent / "data" / "airplane.toml")
WRITING_COMMANDS = [["stats", "airplane"], ["stats", "airplane", "--json"],
                    ["solve", "airplane", "--team"], ["generate", "--tasks", "3"],
                    ["validate", AIRPLANE_FILE]]


@pytest.mark.parametrize("argv", WRITING_COMMANDS, ids=" ".join)
def test_every_command_is_quiet_when_its_reader_has_gone(argv):
    """`hrc-asp stats airplane | head -1` and the like: exit 1, nothing on stderr."""
    process = subprocess.Popen([sys.executable, "-m", "hrc_asp.cli", *argv],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    process.stdout.close()
    err = process.stderr.read()
    assert process.wait(timeout=120) == 1 and err == ""


@pytest.mark.skipif(os.name != "posix", reason="starts the command with its stdout closed")
@pytest.mark.parametrize("argv", WRITING_COMMANDS, ids=" ".join)
def test_a_closed_standard_output_is_one_line_and_exit_1(argv):
    """`hrc-asp generate --tasks 3 >&-`: a write error, said in one line, as any Unix tool."""
    result = subprocess.run([sys.executable, "-m", "hrc_asp.cli", *argv],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: os.close(1), check=False, timeout=120)
    assert result.returncode == 1
    assert result.stderr == "hrc-asp: error: cannot write the output: standard output is " \
                            "closed\n"


@pytest.mark.skipif(os.name != "posix", reason="starts the command with its stdout closed")
def test_a_command_that_writes_a_file_runs_with_standard_output_closed(tmp_path):
    out = tmp_path / "p.toml"
    result = subprocess.run([sys.executable, "-m", "hrc_asp.cli", "generate", "--tasks", "3",
                             "--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, preexec_fn=lambda: os.close(1),
                            check=False, timeout=120)
    assert (result.returncode, result.stderr) == (0, "")
    assert hrc_asp.load_problem(str(out)).n_tasks == 3


def test_console_script_is_installed():
    exe = shutil.which("hrc-asp", path=str(Path(sys.executable).parent))
    assert exe is not None
    result = subprocess.run([exe, "solve", "airplane", "--json"], capture_output=True, text=True,
                            check=False)
    assert result.returncode == 0 and json.loads(result.stdout)["time"] == 67.0
