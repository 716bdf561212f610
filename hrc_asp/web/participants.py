"""The participants of a running study: who they are, where their recording is, the episode
each is playing; several at once, one lock each, rebuilt from their recordings after a restart.

Every state change goes through a :class:`Participant` method under its lock, and is checked
before anything is written: a refused request (:class:`~hrc_asp.web.security.Refusal`) leaves
the recording as it was.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hrc_asp.errors import HrcAspError
from hrc_asp.web.engine import Engine, episode_end, recorded_secret
from hrc_asp.web.security import (
    Refusal,
    matches,
    new_participant_id,
    new_secret,
    secret_sha256,
    valid_id,
)
from hrc_asp.web.study import Study

_log = logging.getLogger(__name__)


@dataclass
class Participant:
    """One participant: the plan of episodes, the recording writer, the session now."""

    id: str
    secret_sha256: str
    plan: list[dict[str, Any]]
    path: Path
    writer: Any
    engine: Engine
    #: The plan index of the episode being played or next to play.
    index: int = 0
    session: Any = None  #: the episode's PlaySession, None between episodes
    #: Decisions made so far in the episode (the step a form answers).
    step: int = 0
    last_end: dict[str, Any] | None = None  #: the verdict of the last episode played
    robots: dict[str, Any] = field(default_factory=dict)
    lock: threading.Lock = field(default_factory=threading.Lock)

    @property
    def finished(self) -> bool:
        """Whether every episode of the plan has been played."""
        return self.index >= len(self.plan)

    @property
    def between(self) -> bool:
        """Whether the participant is between episodes (the last one's verdict shown)."""
        return not self.finished and (self.session is None or self.session.over)

    def choose(self, episode: int, step: int, move: str) -> None:
        """Play ``move`` (a task id or ``"wait"``) as the answer to ``step`` of ``episode``:
        refused (nothing written) unless that is the step now and the move is legal now."""
        session = self.session
        if self.finished or session is None or session.over or episode != self.index:
            raise Refusal(409, "this page is out of date: the episode it answers is over "
                               "(reload the page)")
        if step != self.step:
            raise Refusal(409, f"this page is out of date: it answers decision {step}, the "
                               f"decision now is {self.step} (reload the page)")
        action = _action(session, move)
        reason = session.why_not(action)
        if reason is not None:
            raise Refusal(409, f"that move is not possible now: {reason}")
        session.choose(action)
        self.step += 1
        if session.over:
            self.last_end = episode_end(session)

    def next_episode(self, episode: int) -> None:
        """Start the episode after ``episode`` (the one just finished)."""
        if episode != self.index or not self.between:
            raise Refusal(409, "this page is out of date (reload the page)")
        self.index += 1
        self.session = None
        if not self.finished:
            self.start_episode()

    def start_episode(self) -> None:
        """Start the plan's episode at :attr:`index`."""
        self.session = self.engine.start(self.writer, self.plan[self.index], self.robots)
        self.step = 0


def _action(session: Any, move: str) -> int:
    """The task index or WAIT a form's move names; 400 for one that names nothing."""
    if move == "wait":
        return session.team.wait
    try:
        tid = int(move)
    except ValueError:
        raise Refusal(400, f"not a move: {move[:40]!r} (a task id or wait)") from None
    index = session.problem.index_of.get(tid)
    if index is None:
        raise Refusal(400, f"there is no task {tid}")
    return index


class Participants:
    """The participants of one study, in memory, keyed by id; their recordings in
    ``folder`` (``<id>.jsonl``)."""

    def __init__(self, study: Study, folder: Path) -> None:
        self.study, self.folder = study, Path(folder)
        self.engine = Engine(study)
        self.folder.mkdir(parents=True, exist_ok=True)
        self._known: dict[str, Participant] = {}
        self._lock = threading.Lock()

    def create(self) -> tuple[Participant, str]:
        """A new participant who agreed to the consent text, and their secret; their first
        episode started."""
        with self._lock:  # the id, the number (the files so far) and the file, at once
            while True:
                pid = new_participant_id()
                path = self.folder / f"{pid}.jsonl"
                if pid not in self._known and not path.exists():
                    break
            number = sum(1 for _ in self.folder.glob("*.jsonl"))
            secret = new_secret()
            plan = self.study.plan(number)
            writer = self.engine.new_recording(path, pid, secret_sha256(secret), plan)
            participant = Participant(pid, secret_sha256(secret), plan, path, writer,
                                      self.engine)
            self._known[pid] = participant
        with participant.lock:
            participant.start_episode()
        return participant, secret

    def get(self, pid: str, secret: str) -> Participant:
        """The participant ``pid`` if ``secret`` is theirs (from memory, or rebuilt from the
        recording after a restart); 404 for an unknown id, 403 for a wrong secret."""
        if not valid_id(pid):
            raise Refusal(404, "no such participant")
        with self._lock:
            participant = self._known.get(pid)
            if participant is None:
                path = self.folder / f"{pid}.jsonl"
                if not path.is_file():
                    raise Refusal(404, "no such participant (the code is not one of this "
                                       "study)")
                if not matches(secret, recorded_secret(path)):
                    raise Refusal(403, "the resume code is not valid")
                try:
                    restored = self.engine.restore(path)
                except HrcAspError as exc:  # a recording that does not replay
                    _log.error("cannot resume %s: %s", path, exc)
                    raise Refusal(409, "your recording cannot be resumed (the experimenter "
                                       "can see why in the server's output)") from None
                participant = Participant(
                    pid, restored.header["secret_sha256"], restored.header["plan"], path,
                    restored.writer, self.engine, index=restored.index,
                    session=restored.session, step=restored.step, last_end=restored.last_end,
                    robots=restored.robots)
                self._known[pid] = participant
        if not matches(secret, participant.secret_sha256):
            raise Refusal(403, "the resume code is not valid")
        return participant

    def recordings(self) -> list[Path]:
        """The study's recording files, sorted."""
        return sorted(self.folder.glob("*.jsonl"))

    def close(self) -> None:
        """Close every recording (the server stops); a later request rebuilds the
        participant from the file."""
        with self._lock:
            for participant in self._known.values():
                with participant.lock:
                    participant.writer.close()
            self._known.clear()
