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


def write_csv(path: Path, columns: Sequence[str], rows: Iterable[Mapping[str, object]]) -> None:
    """Write ``rows`` under a header of ``columns`` as CSV (``\\n`` line ends), atomically."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(columns), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_atomically(path, buffer.getvalue())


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
