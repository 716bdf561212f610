"""An ended episode's verdict: a wanted or an unwanted assembly, or one cut off unfinished.

The environments' infos carry two fixed-type flags, ``finished`` (every task done) and
``unwanted`` (the human's or the preference rules' judgement, which only a finished assembly
gets: False until then, and for an episode cut off by its step limit). An unfinished assembly
is not a wanted one, so whatever reports a verdict reads both, through :func:`verdict`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

#: The verdicts :func:`verdict` gives.
VERDICTS = ("wanted", "unwanted", "cut off")


def verdict(finished: bool, unwanted: bool) -> str:
    """``"wanted"`` or ``"unwanted"`` for a finished assembly, ``"cut off"`` for one that
    ended unfinished (whatever ``unwanted`` says)."""
    if not finished:
        return VERDICTS[2]
    return VERDICTS[1] if unwanted else VERDICTS[0]


def info_verdict(info: Mapping[str, Any]) -> str:
    """:func:`verdict` of an episode's last info (or a team summary): its ``finished`` and
    ``unwanted``."""
    return verdict(bool(info["finished"]), bool(info["unwanted"]))


__all__ = ["VERDICTS", "info_verdict", "verdict"]
