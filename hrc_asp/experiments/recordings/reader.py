"""Reading recordings (format: :mod:`hrc_asp.experiments.recordings.format`): the events of a
file checked line by line, grouped into the participant's episodes."""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hrc_asp.errors import RecordingError
from hrc_asp.experiments.recordings.format import (
    FORMAT,
    PARTICIPANT_ID,
    PLAN_FIELDS,
    VERDICTS,
    VERSION,
    WAIT_MOVE,
    missing_field,
)


@dataclass(frozen=True)
class RecordedEpisode:
    """One episode of a recording: its ``episode_start`` (``start``), its ``step`` events in
    order, and its ``episode_end`` (``end``; None while unfinished). ``events`` are all of the
    episode's events, ``refused``, ``stop`` and ``resume`` among them."""

    participant: str
    episode: int
    condition: str
    problem: str
    human_model: Any
    human_options: dict[str, Any]
    rules: dict[str, Any]
    robot: str
    seed: int | None
    start: dict[str, Any]
    steps: tuple[dict[str, Any], ...]
    end: dict[str, Any] | None
    events: tuple[dict[str, Any], ...] = ()

    @property
    def finished(self) -> bool:
        """Whether the assembly was finished (an ``episode_end`` saying so)."""
        return self.end is not None and bool(self.end["finished"])

    @property
    def ended(self) -> bool:
        """Whether the episode has its ``episode_end`` (finished or left)."""
        return self.end is not None

    @property
    def decisions(self) -> tuple[dict[str, Any], ...]:
        """The steps where the human chose (``asked``)."""
        return tuple(step for step in self.steps if step["asked"])


@dataclass(frozen=True)
class Recording:
    """One participant's recording: its header, every complete event, its episodes, and
    whether a torn last line was ignored."""

    path: Path
    header: dict[str, Any]
    participant: str
    events: tuple[dict[str, Any], ...]
    episodes: tuple[RecordedEpisode, ...]
    torn_tail: bool

    def episode(self, index: int) -> RecordedEpisode:
        """The episode of index ``index``; a :class:`RecordingError` if there is none."""
        for episode in self.episodes:
            if episode.episode == index:
                return episode
        raise RecordingError(f"{self.path}: no episode {index} (episodes: "
                             f"{[e.episode for e in self.episodes]})")


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_move(value: Any) -> bool:
    return value == WAIT_MOVE or _is_int(value)


class RecordingParser:
    """The checks of a recording's events, one after another (the reader's and the
    writer's): the state of the file so far, the episode open, the steps expected."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.events: list[dict[str, Any]] = []
        self.episodes: list[dict[str, Any]] = []
        self.open: dict[str, Any] | None = None  # the episode started and not ended
        self.line = 0

    def fail(self, message: str) -> RecordingError:
        """The error of ``message`` at this line."""
        return RecordingError(f"{self.path}:{self.line}: {message}")

    def field(self, event: dict[str, Any], name: str, ok: bool, what: str) -> None:
        if not ok:
            raise self.fail(f"{event['event']} event: field {name!r} must be {what}, got "
                            f"{event.get(name)!r}")

    def add(self, event: Any) -> None:
        """Check ``event``, the file's next (line :attr:`line`), and take it in; a
        :class:`RecordingError` naming the line and the field, taking nothing in."""
        if not isinstance(event, dict):
            raise self.fail(f"not a JSON object: {event!r:.60}")
        seq = len(self.events)
        missing = missing_field(event)
        if missing == "event":
            raise self.fail(f"field 'event': unknown event kind {event.get('event')!r}")
        kind = event["event"]
        for name in ("seq", "utc"):
            if name not in event:
                raise self.fail(f"{kind} event: missing field {name!r}")
        if not _is_int(event["seq"]) or event["seq"] != seq:
            what = "a gap or a repeat" if _is_int(event["seq"]) else "not an integer"
            raise self.fail(f"{kind} event: field 'seq' is {event['seq']!r}, expected {seq} "
                            f"({what})")
        self.field(event, "utc", isinstance(event["utc"], str), "an ISO 8601 time")
        if missing is not None:
            raise self.fail(f"{kind} event: missing field {missing!r}")
        if (seq == 0) != (kind == "participant"):
            raise self.fail("the first event must be the 'participant' header, and only the "
                            f"first (got {kind!r} at seq {seq})")
        episode = getattr(self, f"_{kind}")(event)
        if episode is not None and kind != "episode_start":
            episode["events"].append(event)
        self.events.append(event)

    # ------------------------------------------------------------------ each kind
    # Each kind's checks; the episode the event belongs to (None: none).
    def _participant(self, event: dict[str, Any]) -> None:
        if event["format"] != FORMAT:
            raise self.fail(f"field 'format' is {event['format']!r}, not {FORMAT!r}: not a "
                            "recording")
        if event["version"] != VERSION:
            raise self.fail(f"field 'version' is {event['version']!r}; this library reads "
                            f"version {VERSION}")
        participant = event["participant"]
        self.field(event, "participant", isinstance(participant, str)
                   and PARTICIPANT_ID.fullmatch(participant) is not None,
                   "1 to 64 letters, digits, '_' or '-'")
        self.field(event, "plan", isinstance(event["plan"], list), "a list")
        for n, entry in enumerate(event["plan"]):
            lacking = [name for name in PLAN_FIELDS if name not in entry] \
                if isinstance(entry, dict) else list(PLAN_FIELDS)
            if lacking:
                raise self.fail(f"participant event: field 'plan[{n}]' lacks {lacking[0]!r}")

    def _consent(self, event: dict[str, Any]) -> None:
        if self.open is not None:
            raise self.fail(f"consent event inside episode {self.open['episode']}")
        return None

    def _episode_start(self, event: dict[str, Any]) -> dict[str, Any]:
        episode = event["episode"]
        self.field(event, "episode", _is_int(episode) and episode >= 0, "an index (int >= 0)")
        if self.open is not None:
            raise self.fail(f"episode_start event: field 'episode' is {episode}, but episode "
                            f"{self.open['episode']} has no episode_end yet")
        if any(e["start"]["episode"] == episode for e in self.episodes):
            raise self.fail(f"episode_start event: field 'episode': episode {episode} was "
                            "started before")
        self.field(event, "rules", isinstance(event["rules"], dict), "a dict")
        self.field(event, "human_options", isinstance(event["human_options"], dict), "a dict")
        self.field(event, "show", isinstance(event["show"], dict), "a dict")
        self.field(event, "seed", event["seed"] is None or _is_int(event["seed"]),
                   "an integer or null")
        self.open = {"episode": episode, "start": event, "steps": [], "end": None,
                     "events": [event]}
        self.episodes.append(self.open)
        return self.open

    def _in_episode(self, event: dict[str, Any]) -> dict[str, Any]:
        if self.open is None or event["episode"] != self.open["episode"]:
            where = "no episode is open" if self.open is None else \
                f"episode {self.open['episode']} is open"
            raise self.fail(f"{event['event']} event: field 'episode' is "
                            f"{event['episode']!r}, but {where}")
        return self.open

    def _step(self, event: dict[str, Any]) -> dict[str, Any]:
        episode = self._in_episode(event)
        expected = len(episode["steps"])
        if not _is_int(event["step"]) or event["step"] != expected:
            raise self.fail(f"step event: field 'step' is {event['step']!r}, expected "
                            f"{expected}")
        for name in ("human", "robot"):
            self.field(event, name, _is_move(event[name]), "a task id or 'wait'")
        self.field(event, "asked", isinstance(event["asked"], bool), "true or false")
        for name in ("clock", "clock_after", "fatigue"):
            self.field(event, name, isinstance(event[name], int | float)
                       and not isinstance(event[name], bool), "a number")
        self.field(event, "finished", isinstance(event["finished"], list), "a list")
        episode["steps"].append(event)
        return episode

    def _refused(self, event: dict[str, Any]) -> dict[str, Any]:
        return self._in_episode(event)

    def _stop(self, event: dict[str, Any]) -> dict[str, Any]:
        return self._in_episode(event)

    def _resume(self, event: dict[str, Any]) -> dict[str, Any]:
        return self._in_episode(event)

    def _episode_end(self, event: dict[str, Any]) -> dict[str, Any]:
        episode = self._in_episode(event)
        self.field(event, "verdict", event["verdict"] in VERDICTS, f"one of {VERDICTS}")
        self.field(event, "finished", isinstance(event["finished"], bool), "true or false")
        schedule = event["schedule"]
        self.field(event, "schedule", isinstance(schedule, dict)
                   and all(isinstance(schedule.get(a), list) for a in ("human", "robot")),
                   "a dict of 'human' and 'robot' lists")
        episode["end"] = event
        self.open = None
        return episode

    # ------------------------------------------------------------------ result
    def recording(self, torn: bool) -> Recording:
        """The recording of the events taken in (``torn``: a torn last line followed them)."""
        header = self.events[0]
        episodes = []
        for e in self.episodes:
            start = e["start"]
            episodes.append(RecordedEpisode(
                participant=header["participant"], episode=e["episode"],
                condition=start["condition"], problem=start["problem"],
                human_model=start["human_model"], human_options=start["human_options"],
                rules=start["rules"], robot=start["robot"], seed=start["seed"], start=start,
                steps=tuple(e["steps"]), end=e["end"], events=tuple(e["events"])))
        return Recording(self.path, header, header["participant"], tuple(self.events),
                         tuple(episodes), torn)


def split_lines(data: bytes) -> tuple[list[bytes], bool]:
    """The complete lines of a file's bytes (without their ``\\n``), and whether a torn
    (unterminated, non-empty) last line follows them."""
    lines = data.split(b"\n")
    tail = lines.pop()  # empty when the data ends with a newline
    return lines, bool(tail)


def parse_recording(path: str | Path) -> tuple[RecordingParser, bytes]:
    """The checks of every complete line of the recording in ``path`` (a
    :class:`RecordingError` naming the file, the line and the field for a malformed one), and
    the file's bytes."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as error:
        raise RecordingError(f"{path}: cannot read the recording ({error.strerror})") from None
    lines, _ = split_lines(data)
    parser = RecordingParser(path)
    if not lines:
        raise RecordingError(f"{path}:1: empty: not a recording (no complete header line)")
    for number, raw in enumerate(lines, 1):
        parser.line = number
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise parser.fail("not UTF-8 text") from None
        if not text.strip():
            raise parser.fail("an empty line")
        try:
            event = json.loads(text)
        except json.JSONDecodeError as error:
            raise parser.fail(f"malformed JSON ({error.msg} at column {error.colno})") from None
        parser.add(event)
    return parser, data


def read_recording(path: str | Path) -> Recording:
    """The recording in ``path``, every complete line checked; a :class:`RecordingError` naming
    the file, the line and the field for a malformed one (a torn last line is only noted)."""
    parser, data = parse_recording(path)
    return parser.recording(split_lines(data)[1])


def recording_paths(paths: Iterable[str | Path]) -> list[Path]:
    """The recording files among ``paths``: files as given, folders by their ``*.jsonl``
    (sorted)."""
    found: list[Path] = []
    for path in map(Path, paths):
        if path.is_dir():
            found += sorted(path.glob("*.jsonl"))
        else:
            found.append(path)
    return found


def read_recordings(paths: Iterable[str | Path]) -> list[Recording]:
    """The recordings of files or folders (a folder's ``*.jsonl``, sorted), in that order."""
    return [read_recording(path) for path in recording_paths(paths)]


__all__ = ["RecordedEpisode", "Recording", "RecordingParser", "parse_recording",
           "read_recording", "read_recordings", "recording_paths", "split_lines"]
