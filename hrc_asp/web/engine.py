"""The web app's episodes: each participant's recording, and the play sessions of a study's
plan, started fresh or rebuilt from the recording after a restart.

Each condition has one robot per participant, kept across that participant's episodes of it
(a learning robot learns the participant); after a restart it is rebuilt by replaying the
participant's ended episodes of that condition in order, then the unfinished one is resumed
(:meth:`~hrc_asp.experiments.play.PlaySession.resume`).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hrc_asp.envs.hrc_assembly_v0 import parallel_env
from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments.play import PlaySession
from hrc_asp.experiments.recordings import RecordingWriter, read_recording
from hrc_asp.experiments.recordings.format import participant_header, sha256_text
from hrc_asp.experiments.session_robots import session_robot
from hrc_asp.experiments.teams.run import team_optimum
from hrc_asp.problem.io import load_problem
from hrc_asp.web.study import Study


@dataclass
class Restored:
    """A participant as their recording leaves them: the plan, the writer continuing the
    file, the episode now (``index``), its session (None between episodes), the decisions
    made in it, the last verdict, and the condition's robots."""

    header: dict[str, Any]
    writer: RecordingWriter
    index: int
    session: PlaySession | None
    step: int
    last_end: dict[str, Any] | None
    robots: dict[str, Any] = field(default_factory=dict)


class Engine:
    """Builds a study's episodes; the exact team optimum of each problem computed once (when
    the study shows it)."""

    def __init__(self, study: Study) -> None:
        self.study = study
        self._optima: dict[str, tuple[dict[str, Any] | None, str | None]] = {}
        self._locks: dict[str, threading.Lock] = {}
        self._lock = threading.Lock()

    def new_recording(self, path: Path, participant: str, secret_sha256: str,
                      plan: list[dict[str, Any]]) -> RecordingWriter:
        """A participant's new recording: the header, then their consent."""
        study = self.study
        writer = RecordingWriter(path, participant_header(
            participant, study.name, plan, study_sha256=study.sha256,
            secret_sha256=secret_sha256))
        writer.write({"event": "consent", "text_sha256": sha256_text(study.consent)})
        return writer

    def _env(self, entry: dict[str, Any]) -> Any:
        study = self.study
        return parallel_env(problem=entry["problem"], invalid_action="raise",
                            human_model=study.human_model,
                            human_options=dict(study.human_options), rules=study.rules)

    def _robot(self, robots: dict[str, Any], entry: dict[str, Any], env: Any) -> Any:
        """The participant's robot of ``entry``'s condition (built at its first episode)."""
        key = entry["condition"]
        if key not in robots:
            robots[key] = session_robot(entry["robot"], env.problem, self.study.rules,
                                        entry["seed"])
        return robots[key]

    def optimum(self, problem: str) -> tuple[dict[str, Any] | None, str | None]:
        """The exact team optimum of ``problem`` beside the study's human (None and why; None
        and None when the study does not show it), searched once."""
        if not self.study.show["optimum"]:
            return None, None
        with self._lock:
            lock = self._locks.setdefault(problem, threading.Lock())
        with lock:  # one search per problem; the other problems' participants go on
            if problem not in self._optima:
                study = self.study
                self._optima[problem] = team_optimum(
                    load_problem(problem), study.human_model, dict(study.human_options),
                    study.rules)
            return self._optima[problem]

    def start(self, writer: RecordingWriter, entry: dict[str, Any],
              robots: dict[str, Any]) -> PlaySession:
        """A new session of the plan's ``entry``, recorded by ``writer``."""
        env = self._env(entry)
        optimum, note = self.optimum(entry["problem"])
        study = self.study
        setting: dict[str, Any] = {"problem": entry["problem"], "robot": entry["robot"]}
        if study.human_model is not None:
            setting |= {"human_model": study.human_model,
                        "human_options": dict(study.human_options)}
        return PlaySession(env, self._robot(robots, entry, env), seed=entry["seed"],
                           optimum=optimum, optimum_note=note, setting=setting,
                           writer=writer, episode=entry["episode"],
                           condition=entry["condition"], show=dict(study.show))

    def restore(self, path: Path) -> Restored:
        """A participant rebuilt from their recording (see the module docstring)."""
        recording = read_recording(path)
        header, study = recording.header, self.study
        if (header["study"], header["study_sha256"]) != (study.name, study.sha256):
            raise ConfigurationError(f"{path}: a recording of study {header['study']!r} "
                                     f"(sha256 {header['study_sha256']}), not of the one "
                                     f"served, {study.name!r} (sha256 {study.sha256})")
        plan = header["plan"]
        writer = RecordingWriter(path)
        try:
            robots: dict[str, Any] = {}
            session, last_end, step = None, None, 0
            episodes = sorted(recording.episodes, key=lambda e: e.episode)
            index = len([e for e in episodes if e.ended]) - 1
            for episode in episodes:
                entry = plan[episode.episode]
                env = self._env(entry)
                robot = self._robot(robots, entry, env)
                if episode.ended:  # only replayed: a learning robot catches up
                    PlaySession.resume(env, robot, episode)
                    last_end = episode.end
                    continue
                optimum, note = self.optimum(entry["problem"])
                session = PlaySession.resume(env, robot, episode, writer, optimum=optimum,
                                             optimum_note=note)
                index, step = episode.episode, len(episode.decisions)
                if session.over:  # the end was not written before the interruption
                    last_end = episode_end(session)
        except BaseException:
            writer.close()
            raise
        restored = Restored(recording.header, writer, max(index, 0), session, step, last_end,
                            robots)
        if session is None and last_end is None and plan:  # stopped before episode 0 began
            restored.session = self.start(writer, plan[0], robots)
        return restored


def episode_end(session: PlaySession) -> dict[str, Any]:
    """The verdict of a session that ended, as its ``episode_end`` holds it."""
    return {**session.verdict().as_dict(), "episode": session.episode}


def recorded_secret(path: Path) -> str | None:
    """The SHA-256 of the resume secret a recording's header keeps (None if unreadable)."""
    try:
        return read_recording(path).header.get("secret_sha256")
    except (ValueError, OSError):
        return None
