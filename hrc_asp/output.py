"""Writing result files so that an interruption never leaves a half-written one, and text from
input files (a problem's name) made safe to show in them."""

from __future__ import annotations

import csv
import io
import os
import re
import secrets
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

_NEW_FILE = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
_MARKDOWN_PUNCTUATION = re.compile(r"([!-/:-@\[-`{-~])")  # every ASCII punctuation character


def write_atomically(path: Path, data: str | bytes) -> None:
    """Write ``data`` to ``path`` so that readers see the old file or the whole new one.

    The new file gets the mode a plain ``open(path, "w")`` would give it (0o666 less the umask).
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    while True:  # a fresh temporary name beside the target, created by us alone
        tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
        try:
            fd = os.open(tmp, _NEW_FILE, 0o666)  # the kernel applies the umask, as open() does
            break
        except FileExistsError:
            continue
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data.encode("utf-8") if isinstance(data, str) else data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def csv_text(columns: Sequence[str], rows: Iterable[Sequence[Any] | Mapping[str, Any]]) -> str:
    """CSV text: a header of ``columns``, then one line per row (``\\n`` line ends).

    A row is a sequence of values in column order, or a mapping from column to value (a
    missing column is empty; a key that is not a column raises ``ValueError``).
    """
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    names = list(columns)
    for row in rows:
        if isinstance(row, Mapping):
            extra = set(row) - set(names)
            if extra:
                raise ValueError(f"not a column: {sorted(map(str, extra))[0]}")
            row = [row.get(name, "") for name in names]
        writer.writerow(row)
    return buffer.getvalue()


def write_csv(path: Path, columns: Sequence[str],
              rows: Iterable[Sequence[Any] | Mapping[str, Any]]) -> str:
    """Write :func:`csv_text` of ``columns`` and ``rows`` to ``path`` atomically (see
    :func:`write_atomically`); return the text written."""
    text = csv_text(columns, rows)
    write_atomically(path, text)
    return text


# What a terminal must not receive raw: control characters, lone surrogates, line and paragraph
# separators, and the bidirectional formatting characters that make text read differently
# from what it holds.
_TERMINAL_UNSAFE = re.compile(r"[\x00-\x1f\x7f-\x9f\ud800-\udfff\u2028\u2029\u061c"
                              r"\u200e\u200f\u202a-\u202e\u2066-\u2069]")


def terminal_safe(text: object) -> str:
    r"""``text`` with control and bidirectional formatting characters escaped (``\x1b``).

    For printing text that came from a file or the user (a problem's name, a path) on a
    terminal, where an escape sequence or a line break would be obeyed rather than shown.
    """
    text = str(text)
    return _TERMINAL_UNSAFE.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"),
                                text)


def markdown_text(text: str) -> str:
    """``text`` as literal Markdown: :func:`terminal_safe`, then every ASCII punctuation character
    backslash-escaped (no link, image, HTML tag, heading or table cell can start in it)."""
    return _MARKDOWN_PUNCTUATION.sub(r"\\\1", terminal_safe(text))


def counted(number: object, noun: str, plural: str | None = None) -> str:
    """``number`` and ``noun`` as a report says them: "1 seed", "2 seeds", "0 seeds"
    (``plural``: where adding an "s" is wrong)."""
    return f"{number} {noun if number == 1 else plural or noun + 's'}"
