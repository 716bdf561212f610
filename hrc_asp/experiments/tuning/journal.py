"""A study's journal, ``study.log``, opened after a check of its records.

Optuna's journal is one JSON record per line, appended in one write each. A process killed
during that write leaves its last line cut (no line end): that record never happened, so it
is dropped, as if the process had stopped just before (a trial it left running is then failed
and drawn again, as after any interruption); a last line that is whole but lacks only its line
end is kept. Any other line that is not a record, or records that Optuna cannot replay, mean
a damaged file, refused in one line that names it (and the line), never repaired by guessing.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

from optuna.storages import JournalStorage
from optuna.storages.journal import JournalFileBackend

from hrc_asp.errors import StudyError
from hrc_asp.output import terminal_safe


def _is_record(line: bytes) -> bool:
    """Whether ``line`` is one journal record: a JSON object with an ``op_code``."""
    try:
        record = json.loads(line)
    except ValueError:  # not JSON, or not UTF-8
        return False
    return isinstance(record, dict) and isinstance(record.get("op_code"), int)


def _damaged(path: Path, why: str) -> StudyError:
    return StudyError(f"{terminal_safe(str(path))}: {why}; the study journal is damaged (move "
                      "it away to start the study afresh, or use another --out)")


def check_journal(path: Path) -> None:
    """Check the journal at ``path`` (if any) line by line, mending a cut last line (see the
    module doc, with a warning) and raising :class:`~hrc_asp.errors.StudyError` naming the
    file and the line for any other damage."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return
    except OSError as exc:
        raise StudyError(f"{terminal_safe(str(path))}: cannot read the study journal "
                         f"({exc.strerror or exc})") from None
    lines = data.split(b"\n")
    last = lines.pop()  # b"" when the file ends with a line end, as a whole journal does
    for number, line in enumerate(lines, start=1):
        if not _is_record(line):
            raise _damaged(path, f"line {number} is not a journal record")
    if not last:
        return
    with path.open("r+b") as file:
        if _is_record(last):  # whole, but its line end never came
            file.seek(len(data))
            file.write(b"\n")
            return
        file.truncate(len(data) - len(last))
    warnings.warn(f"{terminal_safe(str(path))}: dropped the cut record at its end (line "
                  f"{len(lines) + 1}, {len(last)} bytes; a write the study's process did not "
                  "finish)", stacklevel=2)


def open_journal(path: Path) -> JournalStorage:
    """The Optuna storage of the journal at ``path`` (made if missing), checked first by
    :func:`check_journal`; records that Optuna cannot replay raise
    :class:`~hrc_asp.errors.StudyError` naming the file."""
    check_journal(path)
    try:
        return JournalStorage(JournalFileBackend(os.fspath(path)))
    except (KeyError, IndexError, TypeError, ValueError, AssertionError) as exc:
        raise _damaged(path, f"its records do not replay ({type(exc).__name__}: "
                             f"{exc})") from None
