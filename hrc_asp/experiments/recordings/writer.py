"""Writing a recording: append-only, one JSON line per event, flushed and ``fsync``'ed per event
(format: :mod:`hrc_asp.experiments.recordings.format`)."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from hrc_asp.errors import RecordingError
from hrc_asp.experiments.recordings.format import FORMAT, VERSION
from hrc_asp.experiments.recordings.reader import RecordingParser, parse_recording

try:
    import fcntl
except ImportError:  # not on this system: no advisory lock
    fcntl = None  # type: ignore[assignment]


def utc_now() -> str:
    """The time now as the events' ``utc`` holds it (ISO 8601, seconds)."""
    return datetime.now(UTC).isoformat(timespec="seconds")


class RecordingWriter:
    """Appends events to one participant's recording.

    A new (missing or empty) file starts with ``header`` (the ``participant`` event; see
    :func:`~hrc_asp.experiments.recordings.format.participant_header`; ``format`` and
    ``version`` are added). An existing file is checked (it must be a recording, of the same
    participant when ``header`` is given) and continued after its last complete line: a torn
    last line is cut off, and ``seq`` goes on from there. While it is open, the file is held
    for it alone (a second writer on it gets a :class:`RecordingError`).

    :param durable: ``fsync`` after every event (off only where losing the last events of a
        crash does not matter, as for a simulation; the file is synced on :meth:`close`).
    :param now: the ``utc`` of each event (default: the time now).
    """

    def __init__(self, path: str | Path, header: dict[str, Any] | None = None, *,
                 durable: bool = True, now: Callable[[], str] = utc_now) -> None:
        self.path = Path(path)
        self.durable, self._now = durable, now
        if header is None and not self.path.is_file():
            raise RecordingError(f"{self.path}: a new recording needs its participant header")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "ab")  # noqa: SIM115 (kept open across events)
        try:
            self._lock()
            self._continue(header)
        except BaseException:
            self._file.close()
            raise
        if self.next_seq == 0:
            assert header is not None
            self.header = self.write({**header, "event": "participant", "format": FORMAT,
                                      "version": VERSION})

    def _lock(self) -> None:
        """Hold the file for this writer alone (an advisory lock, where the system has one)."""
        if fcntl is None:
            return
        try:
            fcntl.flock(self._file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RecordingError(f"{self.path}: another writer has it open") from None

    def _continue(self, header: dict[str, Any] | None) -> None:
        """Check an existing recording and go on after its last complete line."""
        data = self.path.read_bytes()
        if b"\n" in data:
            self._parser, _ = parse_recording(self.path)
            participant = self._parser.events[0]["participant"]
            if header is not None and header.get("participant") != participant:
                raise RecordingError(f"{self.path}: a recording of participant "
                                     f"{participant!r}, not {header.get('participant')!r}")
            self.header = self._parser.events[0]
            keep = data.rindex(b"\n") + 1
        else:  # new, empty, or only a torn header line
            if header is None:
                raise RecordingError(f"{self.path}: a new recording needs its participant "
                                     "header")
            self._parser, keep = RecordingParser(self.path), 0
        if len(data) > keep:  # a torn tail
            self._file.truncate(keep)

    @property
    def next_seq(self) -> int:
        """The ``seq`` of the next event."""
        return len(self._parser.events)

    @property
    def participant(self) -> str:
        """The recording's participant id."""
        return str(self.header["participant"])

    def write(self, event: dict[str, Any]) -> dict[str, Any]:
        """Append ``event`` (its kind in ``"event"``) with the next ``seq`` and the ``utc``
        now, flushed (and synced); the event as it reads back (JSON data). An event the reader
        would refuse there (a missing field, a step outside its episode, ...) raises its
        :class:`RecordingError` instead, and nothing is written."""
        if self._file.closed:
            raise RecordingError(f"{self.path}: the writer is closed")
        kind = event.get("event")
        written = {"event": kind, "seq": self.next_seq, "utc": self._now(),
                   **{k: v for k, v in event.items() if k not in ("event", "seq", "utc")}}
        try:
            line = json.dumps(written, allow_nan=False) + "\n"
        except (TypeError, ValueError) as error:
            raise RecordingError(f"{self.path}: cannot write a {kind!r} event as JSON: "
                                 f"{error}") from None
        read_back = json.loads(line)
        self._parser.line = self.next_seq + 1
        self._parser.add(read_back)  # the reader's checks, before anything is written
        self._file.write(line.encode("utf-8"))
        self._file.flush()
        if self.durable:
            os.fsync(self._file.fileno())
        return read_back

    def close(self) -> None:
        """Sync and close the file (again: nothing)."""
        if not self._file.closed:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["RecordingWriter", "utc_now"]
