"""Running the command line inside a test: its exit status and output, and its one error line."""

from __future__ import annotations

import pytest

from hrc_asp.cli import main


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    """``hrc-asp ARGV``: the exit status, standard output and standard error."""
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err: str) -> str:
    """The one line of a refused command's standard error (no traceback)."""
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("hrc-asp: error: ")
    return lines[0]
