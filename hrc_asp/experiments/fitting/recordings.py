"""The recorded episodes a fit reads: recording files (JSON lines) or folders of them."""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hrc_asp.errors import ConfigurationError


@dataclass
class _Episode:
    """The fields of a recorded episode that a fit reads."""

    participant: str
    episode: int
    problem: str
    start: dict[str, Any]
    steps: list[dict[str, Any]] = field(default_factory=list)


def _files(paths: Iterable[str | Path]) -> list[Path]:
    files: list[Path] = []
    for given in paths:
        path = Path(given)
        if path.is_dir():
            found = sorted(path.glob("*.jsonl"))
            if not found:
                raise ConfigurationError(f"{path}: no recording (*.jsonl) in this folder")
            files.extend(found)
        elif path.is_file():
            files.append(path)
        else:
            raise ConfigurationError(f"{path}: no such recording file or folder")
    return files


def recorded_episodes(paths: Iterable[str | Path]) -> list[_Episode]:
    """Every episode of the recordings, in file order (a torn last line is ignored)."""
    episodes: list[_Episode] = []
    for path in _files(paths):
        lines = path.read_text(encoding="utf-8").splitlines()
        participant = path.stem
        current: dict[int, _Episode] = {}
        for number, line in enumerate(lines, 1):
            try:
                event = json.loads(line)
            except json.JSONDecodeError:
                if number == len(lines):
                    break  # a torn last line
                raise ConfigurationError(f"{path}:{number}: not a JSON line") from None
            kind = event.get("event") if isinstance(event, dict) else None
            if kind == "participant":
                participant = str(event.get("participant", participant))
            elif kind == "episode_start":
                episode = _Episode(participant, int(event["episode"]), str(event["problem"]),
                                   event)
                current[episode.episode] = episode
                episodes.append(episode)
            elif kind == "step":
                if event.get("episode") not in current:
                    raise ConfigurationError(f"{path}:{number}: a step of an episode that did "
                                             "not start")
                current[event["episode"]].steps.append(event)
    return episodes
