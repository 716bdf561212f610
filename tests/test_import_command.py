"""``hrc-asp import``: a published file in, a valid problem file out, or one line and exit 2
with nothing written."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from cli_run import one_error_line, run

from hrc_asp.problem.importers import import_problem
from hrc_asp.problem.io import load_problem


def test_import_writes_a_valid_problem_file_and_says_what_it_holds(
        shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    source = shared_data / "salbp" / "TONGE70.IN2"
    out = tmp_path / "tonge.toml"
    code, stdout, err = run(capsys, "import", str(source), "-o", str(out))
    assert (code, err) == (0, "")
    assert stdout == f"{source}: 70 tasks, 86 precedence arcs, order strength 59.42 % -> {out}\n"
    assert load_problem(out) == import_problem(source)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tonge.toml"]  # no temporary left


def test_import_of_a_sop_file(shared_data: Path, tmp_path: Path,
                              capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "esc07.toml"
    code, stdout, _ = run(capsys, "import", str(shared_data / "sop" / "instances" / "ESC07.sop"),
                          "-o", str(out))
    assert code == 0 and re.search(r": 9 tasks, 12 precedence arcs, order strength 61\.11 % ",
                                   stdout), stdout
    problem = load_problem(out)
    assert problem.setup_names == ("node",) and problem.n_tasks == 9


def test_import_refuses_to_replace_a_file_without_force(
        shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "mertens.toml"
    out.write_text("kept", encoding="utf-8")
    source = str(shared_data / "salbp" / "MERTENS.IN2")
    code, stdout, err = run(capsys, "import", source, "-o", str(out))
    assert code == 2 and stdout == ""
    assert one_error_line(err) == f"hrc-asp: error: {out}: exists already; give --force to " \
                                  "replace it"
    assert out.read_text(encoding="utf-8") == "kept"
    code, _, _ = run(capsys, "import", source, "-o", str(out), "--force")
    assert code == 0 and load_problem(out).n_tasks == 7


@pytest.mark.parametrize(("name", "text", "message"), [
    ("cut.IN2", "5\r\n3\r\n4\r\n", r"cut\.IN2: line 3: the file ends after 2 of the 5 task "
                                   r"times"),
    ("cycle.IN2", "3\r\n1\r\n1\r\n1\r\n1,2\r\n2,3\r\n3,1\r\n-1,-1\r\n",
     r"cycle\.IN2: line 7: precedence '3,1' closes a cycle"),
    ("size.sop", "NAME: s\nTYPE: SOP\nDIMENSION: 3\nEDGE_WEIGHT_TYPE: EXPLICIT\n"
                 "EDGE_WEIGHT_FORMAT: FULL_MATRIX\nEDGE_WEIGHT_SECTION\n3\n0 1\n-1 0\nEOF\n",
     r"size\.sop: line 10: EOF after 4 of the 3 x 3 matrix entries"),
    ("sections.alb", "<number of tasks>\n2\n<precedence relations>\n1,2\n<end>\n",
     r"sections\.alb: line 5: <end> before the section <task times>"),
])
def test_malformed_input_is_one_line_exit_2_and_nothing_written(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str, text: str,
        message: str) -> None:
    source = tmp_path / name
    source.write_text(text, encoding="utf-8", newline="")
    out = tmp_path / "out" / "problem.toml"
    code, stdout, err = run(capsys, "import", str(source), "-o", str(out))
    assert code == 2 and stdout == ""
    assert re.fullmatch(rf"hrc-asp: error: {message}.*", one_error_line(err))
    assert not out.parent.exists()


def test_the_format_option_overrides_the_extension(
        shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    source = tmp_path / "graph.txt"
    source.write_bytes((shared_data / "salbp" / "JACKSON.IN2").read_bytes())
    out = tmp_path / "jackson.toml"
    code, _, err = run(capsys, "import", str(source), "-o", str(out))
    assert code == 2 and "graph.txt: cannot tell the format from the extension '.txt'" in \
        one_error_line(err)
    assert not out.exists()
    code, _, _ = run(capsys, "import", str(source), "-o", str(out), "--format", "in2")
    assert code == 0 and load_problem(out).n_tasks == 11


def test_a_missing_input_file_is_one_line(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "import", str(tmp_path / "none.sop"), "-o",
                       str(tmp_path / "x.toml"))
    assert code == 2 and one_error_line(err).endswith("none.sop: no such file")
