"""Training telemetry: TensorBoard event files through Stable-Baselines3's logger.

One :class:`Telemetry` is one training run's folder of event files. Its ``logger`` is an SB3
:class:`~stable_baselines3.common.logger.Logger` writing only TensorBoard events: the SB3
learners (DQN, A2C, PPO, Rainbow, the human-robot PPO) get it through ``set_logger`` and record
their own scalars into it (``train/loss``, ``train/entropy_loss``, ``rollout/exploration_rate``,
...); the library's own learners (Q-Learning, model-based) record theirs through the same
``record`` calls. Every learner of the single-agent environment also records the episode
metrics of the shared :class:`~hrc_asp.policies.episode_log.EpisodeLogger` once per episode
(``episode/reward``, ``episode/deterministic_time``, ``episode/unwanted``,
``episode/invalid_actions``, ...), and then the logger is dumped; the team learners record
the team's (:mod:`hrc_asp.policies.team.callbacks`). The step of every scalar is the number
of environment steps taken so far, as in SB3.

Without telemetry, nothing here runs: the trainers add no callback and make no ``record`` call
per step. Recording reads numbers and draws no random number, so a run's results are the same
with and without it.

TensorBoard is the optional extra ``tensorboard``; :func:`require_tensorboard` refuses telemetry
without it, before any training.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING

from hrc_asp.errors import ConfigurationError
from hrc_asp.policies.episode_log import EpisodeRecord

if TYPE_CHECKING:
    from stable_baselines3.common.logger import Logger

#: The event files TensorBoard writes (a run's folder holds those of its latest run only).
EVENT_FILES = "events.out.tfevents.*"

def tensorboard_available() -> bool:
    """Whether the ``tensorboard`` package (the extra ``hrc-asp[tensorboard]``) is installed."""
    return importlib.util.find_spec("tensorboard") is not None


def require_tensorboard() -> None:
    """Raise :class:`~hrc_asp.errors.ConfigurationError` (one line) without TensorBoard."""
    if not tensorboard_available():
        raise ConfigurationError("--tensorboard needs TensorBoard: pip install "
                                 "hrc-asp[tensorboard]")


def run_folder(root: str | Path, algorithm: str, group: str, seed: int) -> Path:
    """The event folder of one run: ``root/<algorithm>/<group>/seed<k>`` (``group``: the
    setting, or the problem), stable, so TensorBoard groups runs by algorithm and setting."""
    return Path(root) / _component(algorithm) / _component(group) / f"seed{int(seed)}"


def _component(name: str) -> str:
    """``name`` as one folder name (separators and odd characters replaced)."""
    safe = "".join(c if c.isalnum() or c in "-_.+" else "_" for c in str(name)).strip(".")
    return safe or "_"


class Telemetry:
    """One training run's TensorBoard events, written through SB3's :class:`Logger`.

    Used as a context manager: a run that ends without an exception then removes the event
    files an earlier run left in the same folder, so the folder shows one run (a recomputed
    trial replaces its curves); a run that fails or is interrupted leaves them, beside its own.

    :param folder: the run's folder (created), e.g. :func:`run_folder`'s
    """

    def __init__(self, folder: str | Path) -> None:
        # SB3 (and so torch) is imported only when a run records telemetry: the command line
        # imports this module for every command.
        from stable_baselines3.common.logger import configure

        require_tensorboard()
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self._previous = sorted(self.folder.glob(EVENT_FILES))
        self.logger: Logger = configure(str(self.folder), ["tensorboard"])
        self.steps = 0  # environment steps of the episodes recorded so far
        self._episodes = 0

    def record(self, key: str, value: float) -> None:
        """Record a scalar, written at the next :meth:`dump` (the latest value of a key)."""
        self.logger.record(key, float(value))

    def dump(self, step: int | None = None) -> None:
        """Write what was recorded, at ``step`` (default: the environment steps so far)."""
        self.logger.dump(self.steps if step is None else int(step))

    def episodes(self, records: Sequence[EpisodeRecord], **scalars: float) -> None:
        """Record and dump each record not recorded yet (its episode metrics, at the
        environment steps after it); ``scalars`` (e.g. ``train/loss``, written with the
        episode that just ended) are recorded with the last one."""
        new = records[self._episodes:]
        for n, record in enumerate(new):
            self.steps += record.steps
            if n == len(new) - 1:
                for key, value in scalars.items():
                    self.record(key, value)
            self.record("episode/reward", record.reward)
            self.record("episode/deterministic_time", record.deterministic_time)
            self.record("episode/assembly_time", record.assembly_time)
            self.record("episode/unwanted", record.unwanted)
            self.record("episode/finished", record.finished)
            self.record("episode/invalid_actions", record.invalid_actions)
            self.record("episode/steps", record.steps)
            self.dump()
        self._episodes = len(records)

    def close(self) -> None:
        """Flush and close the event files."""
        self.logger.close()

    def __enter__(self) -> Telemetry:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()
        if kind is None:
            for old in self._previous:
                old.unlink(missing_ok=True)


__all__ = [
    "EVENT_FILES",
    "Telemetry",
    "require_tensorboard",
    "run_folder",
    "tensorboard_available",
]
