"""The episodic, normalized reward of eq. 16 with its outlier filter."""

from __future__ import annotations

import math
from collections import deque
from typing import Any

from hrc_asp.checks import check_integer, check_number
from hrc_asp.errors import ConfigurationError


class RewardNormalizer:
    """Turns a finished assembly's time into the paper's reward (eq. 16).

    * ``-1`` for an unwanted assembly;
    * ``0`` for the first finished assembly (no earlier times to compare with);
    * otherwise ``(maxT - T) / (maxT - minT)`` with ``minT``/``maxT`` the extremes of the
      *previous* episodes' times, so a new record scores above 1 and a new worst below 0;
      a degenerate range (``maxT == minT``) gives 0.

    After scoring, the time enters the history (unwanted ones too). ``minT`` always follows new
    lows. ``maxT`` rises to a new time only if it lies within ``n_std`` standard deviations
    (population standard deviation) of the previous ``window`` episodes' times, which keeps one
    extreme stochastic episode from squashing every later reward; with fewer than two previous
    times there is no spread to judge by and the time is accepted.

    The history lives across episodes, as in the paper: one object can be shared by several
    environments, reset, saved with :meth:`state_dict` and restored with :meth:`from_state`.
    """

    def __init__(self, window: int = 100, n_std: float = 2.0) -> None:
        self.window = check_integer(window, "window", 1)
        self.n_std = check_number(n_std, "n_std", 0.0, numpy=True)
        self.reset()

    def reset(self) -> None:
        """Forget every earlier episode."""
        self.min_time: float | None = None
        self.max_time: float | None = None
        self.episodes = 0
        self._recent: deque[float] = deque(maxlen=self.window)
        self._sum = 0.0  # running sums over the window, for the mean and deviation
        self._sum_sq = 0.0

    @property
    def recent_times(self) -> list[float]:
        """The last ``window`` episodes' times, oldest first."""
        return list(self._recent)

    def accepts_as_max(self, time: float) -> bool:
        """Whether ``time`` passes the outlier filter for raising ``maxT``."""
        n = len(self._recent)
        if n < 2:
            return True
        mean = self._sum / n
        variance = max(self._sum_sq / n - mean * mean, 0.0)
        return abs(time - mean) <= self.n_std * math.sqrt(variance) + 1e-12 * max(1.0, abs(mean))

    def score(self, time: float, unwanted: bool) -> float:
        """The reward for a finished assembly of duration ``time``, without recording it."""
        if unwanted:
            return -1.0
        if self.min_time is None or self.max_time is None:
            return 0.0
        span = self.max_time - self.min_time
        if span <= 0.0:
            return 0.0
        return (self.max_time - time) / span

    def __call__(self, time: float, unwanted: bool) -> float:
        """Score a finished assembly, then record its time in the history."""
        reward = self.score(time, unwanted)
        self.record(time)
        return reward

    def record(self, time: float) -> None:
        """Add a finished episode's time to the history and update ``minT``/``maxT``."""
        time = float(time)
        if not math.isfinite(time):
            raise ConfigurationError(f"assembly time must be finite, got {time}")
        if self.min_time is None or self.max_time is None:
            self.min_time = self.max_time = time
        else:
            self.min_time = min(self.min_time, time)
            if time > self.max_time and self.accepts_as_max(time):
                self.max_time = time
        if len(self._recent) == self.window:
            old = self._recent[0]
            self._sum -= old
            self._sum_sq -= old * old
        self._recent.append(time)
        self._sum += time
        self._sum_sq += time * time
        self.episodes += 1

    def state_dict(self) -> dict[str, Any]:
        """A JSON-serializable snapshot of the normalizer."""
        return {"window": self.window, "n_std": self.n_std, "min_time": self.min_time,
                "max_time": self.max_time, "episodes": self.episodes,
                "recent": list(self._recent)}

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> RewardNormalizer:
        """Rebuild a normalizer from :meth:`state_dict`."""
        normalizer = cls(window=state["window"], n_std=state["n_std"])
        normalizer.min_time = state["min_time"]
        normalizer.max_time = state["max_time"]
        normalizer.episodes = state["episodes"]
        for t in state["recent"]:
            normalizer._recent.append(float(t))
        normalizer._sum = sum(normalizer._recent)
        normalizer._sum_sq = sum(t * t for t in normalizer._recent)
        return normalizer

    def __repr__(self) -> str:
        return (f"RewardNormalizer(episodes={self.episodes}, min_time={self.min_time}, "
                f"max_time={self.max_time}, window={self.window}, n_std={self.n_std})")
