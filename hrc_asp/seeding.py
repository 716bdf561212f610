"""Independent random streams derived from one trial seed.

Gymnasium seeds an environment's ``np_random`` on ``reset(seed=s)`` with the same generator
``numpy.random.default_rng(s)`` returns, and Stable-Baselines3's ``seed=s`` seeds the action
space (again that generator) and re-seeds the environment with ``s``. So a learner must never
use the trial seed both for itself and for the environment: it would draw the environment's
numbers. :func:`trial_seeds` splits one trial seed into one seed per role with NumPy's
``SeedSequence.spawn``; every trainer and every vector environment takes its seeds from here.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from hrc_asp.checks import check_integer
from hrc_asp.errors import ConfigurationError

#: The largest trial seed a study or command accepts (32 bits, as Gymnasium and NumPy's
#: legacy seeding take them); each is split by :func:`trial_seeds` before any library sees it.
MAX_SEED = 2**32 - 1


def check_seeds(seeds: tuple[int, ...] | list[int]) -> None:
    """Check trial seeds: each must be an integer from 0 to :data:`MAX_SEED`.

    Raise :class:`ConfigurationError` naming the first seed that is not.
    """
    for seed in seeds:
        check_integer(seed, "seed", 0, MAX_SEED, numpy=True)


def spawn_seeds(seed: int, n: int, *, bits: int = 32) -> tuple[int, ...]:
    """``n`` independent seeds derived from ``seed``: the children of ``SeedSequence(seed)``.

    Each is a non-negative integer below ``2**bits``. The default 32 bits suit every consumer
    (``reset(seed=)``, ``default_rng``, and SB3's ``seed=``, which calls ``np.random.seed``);
    up to 64 bits make chance collisions rarer where only ``reset(seed=)`` takes them. The
    first ``k`` children do not depend on ``n``, so asking for more seeds keeps the earlier ones.
    """
    check_integer(seed, "seed", 0, numpy=True)
    if not 1 <= bits <= 64:
        raise ConfigurationError(f"bits must be in 1..64, got {bits!r}")
    seeds = []
    for child in np.random.SeedSequence(int(seed)).spawn(n):
        word = int(child.generate_state(1, np.uint64)[0])
        seeds.append(word >> (64 - bits))
    return tuple(seeds)


class TrialSeeds(NamedTuple):
    """The seeds of one trial's random streams."""

    env: int  #: the environment's first ``reset(seed=)`` (task times, the simulated human)
    learner: int  #: the learner's own generator, or SB3's ``seed=`` (torch, NumPy, action space)


def trial_seeds(seed: int) -> TrialSeeds:
    """The environment's and the learner's seeds of trial seed ``seed`` (never equal streams)."""
    return TrialSeeds(*spawn_seeds(seed, len(TrialSeeds._fields)))


def seeds_text(seeds: Sequence[int]) -> str:
    """Seeds as ``--seeds`` takes them: runs of consecutive seeds as ranges (``0-2,5``)."""
    parts, start = [], None
    ordered = list(seeds)
    for n, seed in enumerate(ordered):
        if start is None:
            start = seed
        if n + 1 == len(ordered) or ordered[n + 1] != seed + 1:
            parts.append(str(seed) if seed == start else f"{start}-{seed}")
            start = None
    if len(parts) == 1 and "-" not in parts[0]:
        return f"{parts[0]}-{parts[0]}"  # a lone number is a count of seeds to --seeds
    return ",".join(parts)
