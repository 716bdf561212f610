"""Recordings of play sessions as a dataset: a documented, versioned JSON-lines format (one
file per participant, appended and synced per event), its writer and reader, the replay of a
recorded episode in the team environment, validation, and recordings of simulated humans.

The format is documented in :mod:`hrc_asp.experiments.recordings.format`.
"""

from __future__ import annotations

from typing import Any

from hrc_asp.experiments.recordings.format import (
    FORMAT,
    VERSION,
    participant_header,
    problem_sha256,
    sha256_text,
)
from hrc_asp.experiments.recordings.reader import (
    RecordedEpisode,
    Recording,
    read_recording,
    read_recordings,
    recording_paths,
)
from hrc_asp.experiments.recordings.replay import episode_env, replay_episode
from hrc_asp.experiments.recordings.validate import validate_recording
from hrc_asp.experiments.recordings.writer import RecordingWriter


def __getattr__(name: str) -> Any:
    # simulate_recordings plays PlaySession (hrc_asp.experiments.play), which writes with this
    # package's writer: imported when first asked for, so either may be imported first.
    if name == "simulate_recordings":
        from hrc_asp.experiments.recordings.simulate import simulate_recordings

        return simulate_recordings
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["FORMAT", "VERSION", "RecordedEpisode", "Recording", "RecordingWriter",
           "episode_env", "participant_header", "problem_sha256", "read_recording",
           "read_recordings", "recording_paths", "replay_episode", "sha256_text",
           "simulate_recordings", "validate_recording"]
