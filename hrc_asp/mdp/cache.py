"""Bounded per-state caches: what the dynamics and environments compute once per state.

A cache is a plain ``dict`` read with ``dict.get`` on the hot path; :func:`remember` writes
to it and keeps it within :data:`STATE_CACHE_SIZE` entries.
"""

from __future__ import annotations

from collections.abc import Hashable
from typing import TypeVar

#: The most entries one per-state cache (valid masks, observation arrays) keeps; a full cache
#: is emptied and refilled. Far above the airplane's 256 sets of done tasks, while a random
#: policy on a large problem, which rarely sees a state twice, cannot fill the memory.
STATE_CACHE_SIZE = 1 << 14

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")


def remember(cache: dict[K, V], key: K, value: V) -> V:
    """Store ``value`` under ``key`` in a per-state cache and return it; a cache that holds
    :data:`STATE_CACHE_SIZE` entries is emptied first (reads stay plain ``dict.get``)."""
    if len(cache) >= STATE_CACHE_SIZE:
        cache.clear()
    cache[key] = value
    return value
