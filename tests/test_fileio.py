"""Atomic result files: whole or absent, and created with the mode a plain open() gives."""

from __future__ import annotations

import os
import stat

import pytest

from hrc_asp.output import markdown_text, terminal_safe, write_atomically


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002, 0o000])
def test_new_files_follow_the_umask(tmp_path, umask):
    old = os.umask(umask)
    try:
        write_atomically(tmp_path / "new.txt", "x")
        write_atomically(tmp_path / "sub" / "new.bin", b"x")
        with open(tmp_path / "plain.txt", "w") as handle:
            handle.write("x")
    finally:
        os.umask(old)
    expected = stat.S_IMODE((tmp_path / "plain.txt").stat().st_mode)
    assert expected == 0o666 & ~umask
    for path in (tmp_path / "new.txt", tmp_path / "sub" / "new.bin"):
        assert stat.S_IMODE(path.stat().st_mode) == expected


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "result.csv"
    write_atomically(path, "old\n")
    with pytest.raises(TypeError):
        write_atomically(path, 5)  # type: ignore[arg-type]
    assert path.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["result.csv"]
    write_atomically(path, "new\n")
    assert path.read_text() == "new\n"
    assert [p.name for p in tmp_path.iterdir()] == ["result.csv"]


def test_terminal_safe_and_markdown_text_show_hostile_text_inertly():
    assert terminal_safe("plain name 1.5") == "plain name 1.5"
    assert terminal_safe("a\x1b[31m\r\nb\u2028\x00") == "a\\x1b[31m\\r\\nb\\u2028\\x00"
    assert markdown_text("airplane") == "airplane"
    escaped = markdown_text("x\n![i](http://e/x.png) <b>|*_`#")
    assert "\n" not in escaped and "![" not in escaped and "<b>" not in escaped
    assert escaped.startswith("x\\\\n\\!\\[i\\]")
    assert "\\|" in escaped  # a table cell stays one cell
